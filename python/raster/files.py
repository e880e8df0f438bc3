"""A render's outputs as files, each written atomically (a temporary file
beside the target, renamed over it), so a failure never leaves a partial file.

- colour: ``Frame.save`` (8 or 16 bits, RGB or RGBA).
- depth: ``.npy``, float32 (H, W) view-space depth, ``inf`` where empty; or
  ``.png``, 16-bit grey: 0 where empty, and over the covered pixels
  ``1 + round(65534 (d - d_min) / (d_max - d_min))``, so the nearest is 1 and
  the farthest 65535 (one depth: all 65535).
- normals: ``.npy``, float32 (H, W, 3) world-space unit normals, 0 where
  empty; or ``.png``, RGB ``round((n + 1) / 2 * 255)`` (16-bit: ``* 65535``),
  black where empty.
- ids: ``.npy``, int64 (H, W) triangle ids, -1 where empty; or ``.npz``
  with PyTorch3D's rasteriser outputs: ``pix_to_face`` (H, W) int64,
  ``bary_coords`` (H, W, 3) float32 and ``zbuf`` (H, W) float32 (-1 where
  empty, as PyTorch3D has them).
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

import numpy as np

from ._raster import Frame, write_png

KINDS = {"depth": (".png", ".npy"), "normals": (".png", ".npy"), "ids": (".npy", ".npz")}


def check_suffix(kind: str, path: Path) -> None:
    """Reject a file name whose suffix the output ``kind`` cannot be written as."""
    if path.suffix.lower() not in KINDS[kind]:
        raise ValueError(f"--{kind} {path}: the file must end in {' or '.join(KINDS[kind])}")


def _atomic(path: Path, write) -> None:
    """Call ``write(file)`` on a temporary file beside ``path``, then rename it over ``path``."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise OSError(f"{path}: the folder does not exist")
    # Created as open() creates files (mode 0666 less the umask), unlike mkstemp's 0600.
    tmp = folder / f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp"
    try:
        with open(tmp, "xb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def save_arrays(path: Path, **arrays: np.ndarray) -> None:
    """One array as ``.npy``, or several as ``.npz``, atomically."""
    if Path(path).suffix.lower() == ".npz":
        _atomic(path, lambda f: np.savez_compressed(f, **arrays))
    else:
        (array,) = arrays.values()
        _atomic(path, lambda f: np.save(f, array))


def depth_png(depth: np.ndarray) -> np.ndarray:
    """The depth as 16-bit grey, normalised over the covered pixels (module docstring)."""
    covered = np.isfinite(depth)
    out = np.zeros(depth.shape, dtype=np.uint16)
    if covered.any():
        d = depth[covered].astype(np.float64)
        lo, hi = d.min(), d.max()
        scaled = (d - lo) / (hi - lo) if hi > lo else np.ones_like(d)
        out[covered] = 1 + np.floor(scaled * 65534 + 0.5).astype(np.uint16)
    return out


def normals_png(normals: np.ndarray, covered: np.ndarray, bit_depth: int) -> np.ndarray:
    """The normal map as RGB (n + 1) / 2, black where nothing is drawn."""
    top, dtype = (65535, np.uint16) if bit_depth == 16 else (255, np.uint8)
    out = np.floor((np.clip(normals, -1.0, 1.0) + 1.0) / 2.0 * top + 0.5).astype(dtype)
    out[~covered] = 0
    return out


def save_outputs(frame: Frame, depth=None, normals=None, ids=None, bit_depth: int = 8) -> None:
    """Write the extra outputs a render was asked for to the given paths."""
    if depth is None and normals is None and ids is None:
        return
    covered = np.isfinite(frame.depth)
    if depth is not None:
        if Path(depth).suffix.lower() == ".png":
            write_png(depth, depth_png(frame.depth))
        else:
            save_arrays(depth, depth=frame.depth)
    if normals is not None:
        if Path(normals).suffix.lower() == ".png":
            write_png(normals, normals_png(frame.normals, covered, bit_depth))
        else:
            save_arrays(normals, normals=frame.normals)
    if ids is not None:
        if Path(ids).suffix.lower() == ".npz":
            zbuf = np.where(covered, frame.depth, -1.0).astype(np.float32)
            save_arrays(ids, pix_to_face=frame.ids, bary_coords=frame.bary, zbuf=zbuf)
        else:
            save_arrays(ids, ids=frame.ids)

"""Shared test helpers: the third-party model folder, and a PNG reader that
needs nothing beyond the standard library and NumPy (Pillow may be absent)."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

# ../shared/models, beside the repository (see /work/shared/models/README.md).
MODELS_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "models"

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def models_dir() -> Path:
    """The shared third-party meshes; the test is skipped where they are absent."""
    if not MODELS_DIR.is_dir():
        pytest.skip(f"the shared models folder {MODELS_DIR} is absent")
    return MODELS_DIR


def _chunks(data: bytes):
    """(type, payload) for every chunk, checking each CRC."""
    assert data[:8] == PNG_SIGNATURE, "not a PNG: bad signature"
    at = 8
    while at < len(data):
        (length,) = struct.unpack(">I", data[at : at + 4])
        kind = data[at + 4 : at + 8]
        payload = data[at + 8 : at + 8 + length]
        (crc,) = struct.unpack(">I", data[at + 8 + length : at + 12 + length])
        assert crc == zlib.crc32(kind + payload) & 0xFFFFFFFF, f"bad CRC in chunk {kind!r}"
        yield kind, payload
        at += 12 + length
        if kind == b"IEND":
            return


def png_size(path) -> tuple[int, int]:
    """(width, height) from the IHDR chunk, after checking the signature."""
    data = Path(path).read_bytes()
    assert data[:8] == PNG_SIGNATURE, f"{path} is not a PNG (signature {data[:8]!r})"
    assert data[12:16] == b"IHDR", "the first chunk must be IHDR"
    width, height = struct.unpack(">II", data[16:24])
    return width, height


def _paeth(a: int, b: int, c: int) -> int:
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    if pa <= pb and pa <= pc:
        return a
    return b if pb <= pc else c


def read_png(path) -> np.ndarray:
    """Decode an 8- or 16-bit grey, grey-alpha, RGB or RGBA non-interlaced PNG
    into (H, W, C) uint8 or uint16.

    A small reader for test images (the per-byte filters are Python loops,
    so keep the images small)."""
    chunks = list(_chunks(Path(path).read_bytes()))
    assert chunks[0][0] == b"IHDR" and chunks[-1][0] == b"IEND"
    width, height, bit_depth, colour_type, _, _, interlace = struct.unpack(">IIBBBBB", chunks[0][1])
    assert bit_depth in (8, 16) and colour_type in (0, 2, 4, 6) and interlace == 0, (bit_depth, colour_type, interlace)
    samples = {0: 1, 2: 3, 4: 2, 6: 4}[colour_type]
    # The filters work on bytes, with a 'pixel' of every byte of one pixel's samples.
    channels = samples * bit_depth // 8
    raw = zlib.decompress(b"".join(p for k, p in chunks if k == b"IDAT"))
    stride = width * channels
    assert len(raw) == height * (stride + 1), "IDAT holds the wrong number of bytes"
    out = np.zeros((height, stride), dtype=np.uint8)
    prev = np.zeros(stride, dtype=np.int64)
    for y in range(height):
        ftype = raw[y * (stride + 1)]
        line = np.frombuffer(raw, dtype=np.uint8, count=stride, offset=y * (stride + 1) + 1).astype(np.int64)
        if ftype == 0:
            cur = line
        elif ftype == 1:  # Sub: a running sum per channel
            cur = np.cumsum(line.reshape(width, channels), axis=0).reshape(-1) % 256
        elif ftype == 2:  # Up
            cur = (line + prev) % 256
        elif ftype in (3, 4):  # Average, Paeth: sequential along the row
            cur = np.zeros(stride, dtype=np.int64)
            for i in range(stride):
                a = int(cur[i - channels]) if i >= channels else 0
                b = int(prev[i])
                c = int(prev[i - channels]) if i >= channels else 0
                pred = (a + b) // 2 if ftype == 3 else _paeth(a, b, c)
                cur[i] = (int(line[i]) + pred) % 256
        else:
            raise AssertionError(f"unknown PNG filter type {ftype} in row {y}")
        out[y] = cur
        prev = cur
    if bit_depth == 16:
        return out.view(">u2").astype(np.uint16).reshape(height, width, samples)
    return out.reshape(height, width, channels)


@pytest.fixture
def png():
    """The PNG helpers: ``png.size(path)``, ``png.read(path)``."""

    class _Png:
        size = staticmethod(png_size)
        read = staticmethod(read_png)

    return _Png

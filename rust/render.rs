//! The pipeline: scene and settings in, frame out. Vertices are transformed
//! once per mesh; triangles are binned, by the rows they can cover, to
//! regions (runs of horizontal screen bands), one job each; a region's job
//! sets up its triangles a chunk at a time and walks each of its bands over
//! them, in drawing order (meshes in scene order; a mesh's triangles in its
//! order, its front faces before its back faces where those are drawn). The
//! thread that sets a triangle up draws it (no set-up triangle crosses
//! between cores), a triangle spanning regions is set up in each, and the
//! image is the same bit for bit whatever the thread count.

use crate::camera::Camera;
use crate::clip::{clip_triangle, outside_frustum, ClipPlanes, ClipVertex, MAX_CLIPPED};
use crate::environment::Environment;
use crate::error::{Error, Result};
use crate::adaptive::{self, ErrorBounds};
use crate::affinity;
use crate::frame::{Frame, MeshReport};
use crate::isa::{on_isa, Isa};
use crate::light::{reaches, Light, Material};
use crate::lighting::{Lights, SpecularModel, Viewer};
use crate::mesh::Mesh;
use crate::outputs;
use crate::normals::face_cross;
use crate::raster::coarse::{self, CoarseDepth};
use crate::raster::scan::{scan_triangle, Band, Deferred, SpanShader};
use crate::raster::setup::{polygon_area2, prepare, rows_between, rows_covered, to_window, y_extent, Coverage, Prepared, WindowVertex, ATTRIBUTES};
use crate::refraction::Glass;
use crate::supersample;
use crate::shade::{self, Corners, FlatShader, LitPoint, GouraudShader, PhongShader, ShadeContext, ShadingMode, TexturedShader, Triangle};
use crate::transform::{pose, Posed, Transform};
use crate::transparent::{Layer, NormalShader, Refraction, Resolve, Surface};
use crate::vertex::{self, Vertices};
use glam::{DVec3, DVec4, Vec3};
use rayon::prelude::*;
use std::mem::MaybeUninit;
use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// The largest image side, and the most pixels, a render may ask for: a
/// request beyond them fails at once instead of trying to allocate.
pub const MAX_DIMENSION: u32 = 16384;
pub const MAX_PIXELS: u64 = 1 << 27;

/// Rows per screen band, the unit of work of the span walkers.
const BAND_ROWS: usize = 16;
// A band's rows touched in a tile are one `u16` (`CoarseDepth::touch`).
const _: () = assert!(BAND_ROWS <= coarse::MAX_ROWS);
/// Triangles a region sets up before walking its bands over them: the
/// set-up triangles (about 400 bytes each) stay in the core's cache, and
/// their memory is bounded whatever the mesh size.
const CHUNK: usize = 1024;
/// Regions per thread: enough jobs for the pool to balance unequal regions;
/// more would set up more triangles twice.
const REGIONS_PER_THREAD: usize = 4;
/// Triangles per binning job: a mesh's triangles over `BIN_JOBS_PER_THREAD`
/// jobs for each thread, within these bounds. In jobs of 16,384 alone, one
/// of two threads binned 16,384 of the 20,224-triangle sphere's triangles
/// and the other 3,840, then waited (docs/profile.md, twenty-fifth round).
const BIN_JOB: std::ops::RangeInclusive<usize> = 2048..=16384;
const BIN_JOBS_PER_THREAD: usize = 4;

/// A mesh placed in a scene (an instance): the shared mesh, a material that
/// overrides its own, and its model transform (transform.rs).
#[derive(Clone, Debug)]
pub struct SceneItem {
    pub mesh: Arc<Mesh>,
    pub material: Option<Material>,
    pub transform: Transform,
}

#[derive(Clone, Debug, Default)]
pub struct Scene {
    pub items: Vec<SceneItem>,
    pub lights: Vec<Light>,
    /// Global ambient `La`.
    pub ambient: Vec3,
    pub background: Vec3,
    /// What reflected and refracted rays see; None: the background colour.
    pub environment: Option<Environment>,
}

#[derive(Clone, Debug)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    pub shading: ShadingMode,
    pub specular: SpecularModel,
    /// None: on for perspective cameras, off for orthographic (SPEC.md).
    pub local_viewer: Option<bool>,
    pub two_sided: bool,
    pub cull_back_faces: bool,
    /// None: all cores.
    pub threads: Option<usize>,
    pub linear: bool,
    pub depth: bool,
    /// The id buffer: which triangle is drawn at each pixel.
    pub ids: bool,
    /// Each pixel's perspective-correct barycentric weights over its triangle's vertices.
    pub bary: bool,
    /// The normal map: each pixel's world-space surface normal.
    pub normals: bool,
    /// Encode `rgb` (and `rgb16`) with the sRGB transfer function.
    pub srgb: bool,
    /// A 16-bit copy of the colour.
    pub rgb16: bool,
    /// An alpha channel: 255 where a triangle covers the pixel, 0 elsewhere.
    pub alpha: bool,
    /// Auto shading's tolerance, in 8-bit levels.
    pub tolerance: f32,
    /// Decide everything (modes, lights) but draw nothing: for `explain`.
    pub dry_run: bool,
    /// Report each drawn triangle's error bounds (adaptive.rs).
    pub error_bounds: bool,
    /// Which interfaces of transparent meshes bend rays (transparent.rs).
    pub refraction: Refraction,
    /// Setup's and the span loop's instruction set; None: `Isa::detect()`. A
    /// set the CPU lacks is lowered to the best it has (`Isa::supported`).
    pub isa: Option<Isa>,
    /// Sub-samples a pixel for anti-aliasing: 1, 4, 9 or 16 (supersample.rs).
    pub samples: u32,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 512,
            height: 512,
            shading: ShadingMode::Phong,
            specular: SpecularModel::Blinn,
            local_viewer: None,
            two_sided: false,
            cull_back_faces: false,
            threads: None,
            linear: false,
            depth: false,
            ids: false,
            bary: false,
            normals: false,
            srgb: false,
            rgb16: false,
            alpha: false,
            tolerance: 1.0,
            dry_run: false,
            error_bounds: false,
            refraction: Refraction::Double,
            isa: None,
            samples: 1,
        }
    }
}

/// Reject a tolerance that is not a positive number of levels.
fn check_tolerance(tolerance: f32) -> Result<()> {
    if tolerance.is_finite() && tolerance > 0.0 {
        Ok(())
    } else {
        Err(Error::Invalid(format!("tolerance must be a positive number of 8-bit levels, got {tolerance}")))
    }
}

/// Reject image sizes that are empty or too large to allocate sensibly.
pub fn check_size(width: u32, height: u32) -> Result<()> {
    if width == 0 || height == 0 || width > MAX_DIMENSION || height > MAX_DIMENSION || width as u64 * height as u64 > MAX_PIXELS {
        return Err(Error::Invalid(format!(
            "image size {width}x{height} is invalid: each side must be 1 to {MAX_DIMENSION} pixels and the total at most {MAX_PIXELS}"
        )));
    }
    Ok(())
}

/// A render worker's stack in an unoptimised build (`thread_pool`).
const DEBUG_STACK: usize = 16 << 20;

/// A rayon pool of `threads` workers (default: all cores), kept for reuse.
pub(crate) fn thread_pool(threads: Option<usize>) -> Result<Arc<rayon::ThreadPool>> {
    static POOLS: Mutex<Vec<(usize, Arc<rayon::ThreadPool>)>> = Mutex::new(Vec::new());
    let n = threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if n == 0 || n > 1024 {
        return Err(Error::Invalid(format!("threads must be 1 to 1024, got {n}")));
    }
    let mut pools = POOLS.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, p)) = pools.iter().find(|(k, _)| *k == n) {
        return Ok(p.clone());
    }
    // A worker a CPU, where the pool has every CPU the process may run on (affinity.rs).
    let cpus = affinity::binding(n, &affinity::allowed_cpus(), std::env::var("RASTER_BIND_THREADS").ok().as_deref());
    let mut builder = rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .thread_name(|i| format!("raster-{i}"))
        .start_handler(move |i| {
            if let Some(cpus) = &cpus {
                affinity::bind_current_thread(cpus[i]);
            }
        });
    // Unoptimised (`cargo test`: opt-level 0, Cargo.toml), every inlined
    // temporary keeps a stack slot of its own, and the Rust tests' render
    // workers overflowed std's 2 MiB stacks (and 6 MiB ones); optimised
    // builds render within std's default.
    if cfg!(debug_assertions) {
        builder = builder.stack_size(DEBUG_STACK);
    }
    let pool = builder
        .build()
        .map_err(|e| Error::Invalid(format!("could not start {n} threads: {e}")))?;
    let pool = Arc::new(pool);
    pools.push((n, pool.clone()));
    Ok(pool)
}

/// Render `scene` through `camera`. Setting `cancel` from another thread
/// stops the render within one chunk of triangles per region, with `Error::Cancelled`.
pub fn render(scene: &Scene, camera: &Camera, settings: &RenderSettings, cancel: &AtomicBool) -> Result<Frame> {
    check_size(settings.width, settings.height)?;
    check_tolerance(settings.tolerance)?;
    let n = supersample::factor(settings)?;
    let pool = thread_pool(settings.threads)?;
    if n == 1 {
        return pool.install(|| render_in_pool(scene, camera, settings, cancel, outputs::finish));
    }
    // Drawn n times larger, finished there but for the encodings, then reduced.
    let big = RenderSettings { width: settings.width * n, height: settings.height * n, ..settings.clone() };
    let (width, height) = (settings.width as usize, settings.height as usize);
    pool.install(|| {
        render_in_pool(scene, camera, &big, cancel, |frame, big, zbuf, bary, colour, instances| {
            outputs::finish(frame, &RenderSettings { srgb: false, rgb16: false, alpha: false, ..big.clone() }, zbuf, bary, None, instances);
            let colour = colour.expect("a supersampled render keeps its colour");
            let (small, colour) = supersample::reduce(frame, zbuf, colour, n as usize, width, height, settings.alpha);
            *frame = small;
            // The encodings of the reduced colour; everything else is done.
            outputs::finish(frame, &RenderSettings { alpha: false, bary: false, normals: false, ids: true, ..settings.clone() }, &[], None, Some(&colour), &[]);
        })
    })
}

/// A region's set-up triangles: a chunk of them, and per band of the region
/// the indices of those that touch it.
struct ChunkWork {
    tris: Vec<Triangle>,
    /// The region's first band; `bins` has one entry per band of it.
    band0: usize,
    bins: Vec<Vec<u32>>,
    /// Original triangles set up, by the mode they are drawn in, counted by
    /// the region of their first piece's first row (for the mesh, kept across chunks).
    drawn: [u64; 3],
    /// Where asked for, each set-up triangle's id and error bounds (likewise).
    bounds: Vec<(u32, ErrorBounds)>,
    /// Untextured flat triangles (by index in `tris`) and where to light
    /// them: lit together once the chunk is set up, eight at a time.
    flat: Vec<(u32, LitPoint)>,
    /// The region's coarse depth, that setup drops hidden triangles by
    /// (kept across chunks and meshes; empty until a mesh first drops
    /// them, `draw_region`), and how many of those counted in `drawn` it dropped.
    coarse: CoarseDepth,
    occluded: u64,
    /// The triangles of the chunk being drawn, gathered from the region's
    /// lists (`draw_region`; kept for its capacity).
    faces: Vec<u32>,
}

impl ChunkWork {
    /// Empty the chunk for the next (the counts stay).
    fn clear(&mut self) {
        self.tris.clear();
        self.bins.iter_mut().for_each(Vec::clear);
        self.flat.clear();
    }

    /// For `bands` bands from band `band0`.
    fn new(band0: usize, bands: usize) -> ChunkWork {
        ChunkWork { tris: Vec::with_capacity(CHUNK), band0, bins: vec![Vec::new(); bands], drawn: [0; 3], bounds: Vec::new(), flat: Vec::new(), coarse: CoarseDepth::default(), occluded: 0, faces: Vec::with_capacity(CHUNK) }
    }

    /// The region's bands that `coverage`'s rows fall in, as indices into
    /// `bins`; None where its rows miss the region.
    #[inline(always)]
    fn bins_of(&self, coverage: &Coverage) -> Option<std::ops::RangeInclusive<usize>> {
        let first = (coverage.first_row as usize / BAND_ROWS).max(self.band0);
        let last = (coverage.last_row as usize / BAND_ROWS).min(self.band0 + self.bins.len() - 1);
        (first <= last).then(|| first - self.band0..=last - self.band0)
    }

    /// Whether a triangle whose first piece is `coverage` is counted here:
    /// by the region of that piece's first row, so once whatever the regions.
    #[inline(always)]
    fn owns(&self, coverage: &Coverage) -> bool {
        (coverage.first_row as usize / BAND_ROWS).wrapping_sub(self.band0) < self.bins.len()
    }

    /// Light the chunk's untextured flat triangles (`tinted`: with their vertex colours).
    #[inline(always)]
    fn light_flat(&mut self, ctx: &ShadeContext, tinted: bool) {
        let (flat, tris) = (&self.flat, &mut self.tris);
        ctx.light_all(flat.len(), tinted, |k| Some(flat[k].1), |k, c| shade::flat_inputs(&mut tris[flat[k].0 as usize], c));
    }

    /// Whether what the region's bands already hold hides all of `piece`
    /// (`CoarseDepth::hides`), so that it need not be set up; counted as
    /// drawn in `mode` (its pixels would all fail the depth test) and as
    /// occluded, by the region that counts it (`owns`).
    #[inline(always)]
    fn hidden(&mut self, piece: &Prepared, mode: ShadingMode) -> bool {
        let Some(bands) = self.bins_of(&piece.coverage) else { return false };
        let (first, last) = piece.coverage.columns();
        // Most triangles that are seen fail the first, cheap look at their
        // nearest vertex; only the exact bound may drop one.
        let coarse = &self.coarse;
        if !coarse.hides(bands.clone(), first, last, piece.nearest_vertex_depth()) || !coarse.hides(bands, first, last, piece.nearest_depth()) {
            return false;
        }
        if self.owns(&piece.coverage) {
            self.drawn[mode as usize] += 1;
            self.occluded += 1;
        }
        true
    }

    /// Bin the next triangle, the set-up `piece`, to the region's bands it
    /// touches (with `coarse`, marking its columns there for the coarse
    /// depth's update), and make room for it: the caller builds it in place (`add`).
    /// `Vec::push` of a built triangle copied its 400 bytes from the stack,
    /// after the check for room (docs/profile.md, sixteenth round).
    #[inline(always)]
    fn next_slot(&mut self, piece: &Prepared, coarse: bool) -> &mut std::mem::MaybeUninit<Triangle> {
        let i = self.tris.len() as u32;
        if let Some(bins) = self.bins_of(&piece.coverage) {
            let (first, last) = piece.coverage.columns();
            let (row0, row1) = (piece.coverage.first_row as usize, piece.coverage.last_row as usize);
            for b in bins {
                self.bins[b].push(i);
                if coarse {
                    // The piece's rows within band b, from the band's first.
                    let y0 = (self.band0 + b) * BAND_ROWS;
                    self.coarse.touch(b, first, last, row0.max(y0) - y0, row1.min(y0 + BAND_ROWS - 1) - y0);
                }
            }
        }
        self.tris.reserve(1);
        &mut self.tris.spare_capacity_mut()[0]
    }

    /// Count in the triangle written to `next_slot`'s slot.
    ///
    /// Safety: the caller has written the slot that `next_slot` last returned.
    #[inline(always)]
    unsafe fn add(&mut self) {
        self.tris.set_len(self.tris.len() + 1);
    }
}

/// What assembling one mesh's triangles reads.
#[derive(Clone, Copy)]
struct Assembly<'a> {
    mesh: &'a Mesh,
    /// Its vertices in world space.
    posed: &'a Posed<'a>,
    verts: &'a Vertices,
    ctx: &'a ShadeContext<'a>,
    mode: ShadingMode,
    planes: ClipPlanes,
    settings: &'a RenderSettings,
    /// The item's material replaces the mesh's own.
    overridden: bool,
    /// The scene id of the mesh's first triangle.
    first_id: u32,
    /// Back faces are culled: asked for, or none can be seen (`hidden_back_faces`).
    cull: bool,
    /// Triangles that the coarse depth hides are dropped (`ChunkWork::hidden`),
    /// and the tiles they write kept up to date: where back faces are drawn
    /// (half an open mesh's triangles, most of them behind front faces).
    /// A mesh whose back faces are culled has few hidden triangles, too
    /// few to pay for the tests and the updates (the Armadillo, whose front
    /// faces hide 642 of 126,992 at 1080p, took 13% more instructions a
    /// frame with them). Not where auto's choice or the error bounds are
    /// wanted of every triangle, nor for transparent materials (whose
    /// passes read no depth buffer of their own). Tiles a mesh without it
    /// writes keep their older, farther bound: a mesh after it is tested
    /// against that, which drops less but never wrongly.
    occlusion: bool,
    /// The mesh has `LARGE_MESH` triangles or more: setup asks for their
    /// indices and material ids ahead of use (`set_up`).
    large: bool,
}

/// Triangles from which setup asks for a triangle's indices and material id
/// ahead of use. A smaller mesh's indices and ids (16 bytes a triangle)
/// stay in a core's cache, and asking cost the 20,224-triangle sphere 3% to
/// 5% of its Gouraud frame at two threads; the Armadillo's frame took 0.84x
/// to 0.91x its time with them (docs/profile.md, nineteenth round).
const LARGE_MESH: usize = 1 << 16;

/// Index into the item's material table of triangle `f`'s material.
fn material_index(mesh: &Mesh, overridden: bool, f: usize) -> u32 {
    if overridden {
        0
    } else {
        mesh.material_ids[f]
    }
}

impl Assembly<'_> {

    /// Assemble triangle `f`: cull what cannot be seen, clip what crosses a
    /// plane, set up each piece and hand it to `out`.
    #[inline(always)]
    fn triangle(&self, f: usize, out: &mut ChunkWork) {
        let idx = self.corner_indices(f);
        let (w, h) = (self.settings.width as i32, self.settings.height as i32);
        let cull = self.cull;
        // Inside every clip plane (the common case): nothing to clip, and prepare culls what is off screen.
        if let Some(v) = self.verts.window_corners(&idx) {
            if let Some(p) = prepare(v, None, w, h, cull) {
                if !(self.occlusion && out.hidden(&p, self.mode)) {
                    self.emit(f, &idx, std::slice::from_ref(&p), out);
                }
            }
            return;
        }
        let Some((poly, n)) = self.clipped(&idx) else { return };
        let mut pieces = [Prepared::NONE; MAX_CLIPPED - 2];
        let mut count = 0;
        for k in 1..n.saturating_sub(1) {
            let piece = [poly[0], poly[k], poly[k + 1]];
            let win = piece.map(|v| to_window(v.clip, w as f64, h as f64));
            if let Some(p) = prepare(win, Some(piece.map(|v| v.bary)), w, h, cull) {
                pieces[count] = p;
                count += 1;
            }
        }
        if count > 0 {
            self.emit(f, &idx, &pieces[..count], out);
        }
    }

    /// The triangle with corners `idx`, one that crosses a clip plane, clipped
    /// to the frustum: a polygon and its corner count (fewer than 3 where
    /// nothing is left); None where it lies wholly outside one plane.
    /// Setup (`triangle`) and binning (`rows`) clip alike, so a triangle is
    /// binned by the rows of the very polygon its pieces are cut from.
    /// Inlined into each, as the code it replaced was: out of line, the
    /// 306,176-triangle sphere's Gouraud frame (which clips nothing) took
    /// 1.04x its time at two threads.
    #[inline(always)]
    fn clipped(&self, idx: &[usize; 3]) -> Option<([ClipVertex; MAX_CLIPPED], usize)> {
        let clip = idx.map(|i| self.verts.clip(self.posed.positions[i]));
        if outside_frustum(&clip) {
            return None;
        }
        let mut poly = [ClipVertex { clip: DVec4::ZERO, bary: DVec3::ZERO }; MAX_CLIPPED];
        let n = clip_triangle(&self.planes, &clip, &mut poly);
        Some((poly, n))
    }

    /// Ask for what setting up triangle `f` reads of its vertices and its
    /// material id (`all`: or only the vertices' window positions, what binning reads) to be brought
    /// into cache: a mesh's triangles may name vertices far apart in its
    /// arrays (the Armadillo's consecutive corners lie a median 4,289
    /// vertices apart), each read a miss that the hardware prefetcher
    /// cannot foresee.
    #[inline(always)]
    fn prefetch_corners(&self, f: usize, all: bool) {
        let (verts, posed) = (self.verts, self.posed);
        if all && self.large && !self.overridden {
            prefetch_item(&self.mesh.material_ids, f);
        }
        for i in self.corner_indices(f) {
            prefetch_item(&verts.window, i);
            if all {
                prefetch_item(&posed.positions, i);
                // Where the vertex stage lit the vertices (Gouraud), setup
                // reads their colours, and a normal only for a corner lit
                // at setup (`Corners::normal`).
                if verts.colours.is_empty() {
                    prefetch_item(&posed.normals, i);
                } else {
                    prefetch_item(&verts.colours, i);
                    prefetch_item(&verts.colour_material, i);
                }
            }
        }
    }

    /// Triangle `f`'s vertex indices. A mirrored instance is wound the other
    /// way: reversed, its front faces stay front.
    #[inline(always)]
    fn corner_indices(&self, f: usize) -> [usize; 3] {
        let [i0, i1, i2] = self.mesh.indices[f];
        if self.posed.mirror { [i0 as usize, i2 as usize, i1 as usize] } else { [i0 as usize, i1 as usize, i2 as usize] }
    }

    /// The rows triangle `f` can cover, to bin it by before it is set up, and
    /// whether it is front-facing (what `fronts_first` orders by); None where
    /// it covers none. Inside every clip plane, `prepare`'s own tests of
    /// them; crossing one, the rows of its clipped polygon, which hold its
    /// pieces' rows, and the polygon's facing (`polygon_area2`).
    #[inline(always)]
    fn rows(&self, f: usize) -> Option<(i64, i64, bool)> {
        let idx = self.corner_indices(f);
        let (w, h) = (self.settings.width as f64, self.settings.height as i32);
        if let Some(v) = self.verts.window_corners(&idx) {
            return rows_covered(&v, h, self.cull);
        }
        let (poly, n) = self.clipped(&idx)?;
        let mut win = [WindowVertex { x: 0, y: 0, z: 0.0, inv_w: 0.0 }; MAX_CLIPPED];
        for (out, v) in win.iter_mut().zip(&poly[..n]) {
            *out = to_window(v.clip, w, h as f64);
        }
        let (ymin, ymax) = y_extent(&win[..n]);
        let rows = (n >= 3).then(|| rows_between(ymin, ymax, h)).flatten()?;
        Some((rows.0, rows.1, polygon_area2(&win[..n]) < 0))
    }

    /// Triangle `f` as shading sees it; None where it has zero area (SPEC.md:
    /// not drawn).
    #[inline(always)]
    fn corners(&self, f: usize, idx: &[usize; 3]) -> Option<Corners<'_>> {
        let (mesh, verts, posed) = (self.mesh, self.verts, self.posed);
        let [i0, i1, i2] = *idx;
        let positions = [posed.positions[i0], posed.positions[i1], posed.positions[i2]];
        let face = face_cross(positions[0], positions[1], positions[2])?;
        let material = material_index(mesh, self.overridden, f);
        // Gouraud's vertex colours, where the vertex stage lit the vertex
        // with this material (never one whose normal falls back: `light_vertices`).
        let colour = |i: usize| (!verts.colours.is_empty() && verts.colour_material[i] == material).then(|| verts.colours[i]);
        Some(Corners {
            positions,
            normals: &posed.normals,
            indices: *idx,
            face,
            material,
            tints: mesh.colours.as_ref().map(|c| [c[i0], c[i1], c[i2]]),
            colours: [colour(i0), colour(i1), colour(i2)],
        })
    }

    /// The mode a piece of a triangle is drawn in: the requested one, or
    /// Auto's choice within the tolerance.
    fn mode_for(&self, bounds: Option<ErrorBounds>) -> ShadingMode {
        match (self.mode, bounds) {
            (ShadingMode::Auto, Some(b)) => b.choose(self.settings.tolerance),
            (ShadingMode::Auto, None) => ShadingMode::Phong,
            (mode, _) => mode,
        }
    }

    /// A piece's error bounds: every piece's where they are asked for; for
    /// auto, where they are worth computing. On a piece of fewer than
    /// `adaptive::MIN_PIXELS` pixels Phong costs less than the bounds would
    /// (and is exact), so auto draws it in Phong without them.
    #[inline(always)]
    fn bounds_for(&self, corners: &Corners, piece: &Prepared) -> Option<ErrorBounds> {
        if self.settings.error_bounds || (self.mode == ShadingMode::Auto && piece.pixel_area() >= adaptive::MIN_PIXELS) {
            Some(adaptive::error_bounds(self.ctx, corners, piece.front))
        } else {
            None
        }
    }

    /// Finish the set-up of triangle `f`'s pieces that cover pixels, with
    /// what shading needs, and hand them to `out`.
    #[inline(always)]
    fn emit(&self, f: usize, idx: &[usize; 3], pieces: &[Prepared], out: &mut ChunkWork) {
        // The pieces of a triangle spanning regions are set up in each; only those touching this one are kept.
        if !pieces.iter().any(|p| out.bins_of(&p.coverage).is_some()) {
            return;
        }
        let Some(corners) = self.corners(f, idx) else { return };
        let positions = corners.positions;
        let uv = |k: usize| self.mesh.uvs.as_ref().map_or([0.0; 2], |t| t[idx[k]].map(f64::from));
        let counted_here = out.owns(&pieces[0].coverage);
        let id = self.first_id + f as u32;
        // Transparent triangles go to the transparent passes, which read Phong's normals.
        let material = &self.ctx.materials[corners.material as usize];
        let transparent = material.glass.is_some();
        // A texture is sampled per pixel in every mode; auto's bounds do not model it (Phong).
        let textured = material.texture.is_some() && self.mesh.uvs.is_some() && !transparent;
        for (k, p) in pieces.iter().enumerate() {
            if out.bins_of(&p.coverage).is_none() {
                continue;
            }
            let bounds = if transparent || textured { None } else { self.bounds_for(&corners, p) };
            let mode = if transparent { ShadingMode::Phong } else { self.mode_for(bounds) };
            if k == 0 && counted_here {
                out.drawn[mode as usize] += 1;
                out.bounds.extend(bounds.map(|b| (id, b)));
            }
            // The passes want the outward normal of back faces too: never flipped.
            let (a, b, face_normal) = shade::inputs(mode, self.ctx, &corners, p.front || transparent, textured);
            // Untextured Gouraud reads its clamped vertex colours `a` through
            // planes (`GouraudShader`), the weights only for the linear output.
            let gouraud = mode == ShadingMode::Gouraud && !textured;
            let needs = Needs {
                position: mode == ShadingMode::Phong && !transparent,
                colour: gouraud,
                view_depth: self.settings.depth || transparent,
                uv: textured,
            };
            // Only the planes asked for read the attributes, and only those are
            // gathered. Attributes 0..3 are the world position, or Gouraud's colours.
            let corner = |k: usize| {
                let p = if needs.colour { a[k] } else { positions[k] };
                let [u, v] = if needs.uv { uv(k) } else { [0.0; 2] };
                let view_depth = if needs.view_depth { self.verts.view_depth[idx[k]] } else { 0.0 };
                [p.x as f64, p.y as f64, p.z as f64, view_depth, u, v]
            };
            let attrs = if needs.position || needs.colour || needs.view_depth || needs.uv { [corner(0), corner(1), corner(2)] } else { [[0.0; ATTRIBUTES]; 3] };
            let tinted = corners.tints.is_some();
            if mode == ShadingMode::Flat && !textured {
                out.flat.push((out.tris.len() as u32, shade::flat_point(self.ctx, &corners, p.front)));
            }
            out.next_slot(p, self.occlusion).write(Triangle { setup: p.finish(&attrs), a, b, face_normal, material: corners.material, mode, transparent, tinted, textured, id });
            // SAFETY: the slot `next_slot` returned was just written.
            unsafe { out.add() };
        }
    }
}

/// Which attributes a triangle's pixels read, and so which of them setup
/// gathers (the planes of the others are computed from zeros, and never read).
#[derive(Clone, Copy, Debug)]
struct Needs {
    /// The world position (Phong).
    position: bool,
    /// Gouraud's clamped vertex colours, in the position's place
    /// (`scan::GOURAUD_COLOUR`): planes of the same three attributes.
    colour: bool,
    /// The view depth (the depth output).
    view_depth: bool,
    /// The texture coordinates (a textured material).
    uv: bool,
}

/// Set up triangles `faces` into `work`, and light its flat triangles.
#[inline(always)]
fn set_up(asm: &Assembly, faces: &[u32], work: &mut ChunkWork) {
    work.clear();
    for (k, &f) in faces.iter().enumerate() {
        // The corner indices that the prefetch below will read, further ahead:
        // a region's faces skip those binned elsewhere, and perf put 6% of
        // setup's time at two threads on that read (docs/profile.md, nineteenth round).
        if asm.large {
            if let Some(&further) = faces.get(k + 2 * CORNERS_AHEAD) {
                prefetch_item(&asm.mesh.indices, further as usize);
            }
        }
        if let Some(&ahead) = faces.get(k + CORNERS_AHEAD) {
            asm.prefetch_corners(ahead as usize, true);
        }
        asm.triangle(f as usize, work);
    }
    work.light_flat(asm.ctx, asm.mesh.colours.is_some());
}

/// `set_up` compiled for AVX2: the float64 setup and the batched lighting
/// in 256-bit registers. Like the span loop it fuses nothing (no FMA), so
/// every instruction set sets up the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn set_up_avx2(asm: &Assembly, faces: &[u32], work: &mut ChunkWork) {
    set_up(asm, faces, work)
}

/// `set_up` with the instruction set `isa`.
fn set_up_chunk(asm: &Assembly, faces: &[u32], work: &mut ChunkWork, isa: Isa) {
    on_isa!(isa, set_up_avx2(asm, faces, work), set_up(asm, faces, work))
}

/// How many triangles ahead of the one set up (or binned) setup asks for
/// its vertices to be brought into cache.
const CORNERS_AHEAD: usize = 8;

/// Triangles a band walks between looks at the cancel flag.
const CANCEL_EVERY: usize = 64;

/// How many triangles ahead of the one drawn a band's walk asks for the
/// set-up triangle to be brought into cache.
const PREFETCH_AHEAD: usize = 4;

/// Ask for `value`'s cache lines ahead of its use: a band reads its set-up
/// triangles by index, a pattern the hardware prefetcher does not follow.
#[inline(always)]
fn prefetch<T>(value: &T) {
    let p = value as *const T as *const u8;
    for line in (0..std::mem::size_of::<T>()).step_by(64) {
        prefetch_line(p.wrapping_add(line));
    }
}

/// Ask for item `i` of `items` (its first and last byte's lines) ahead of
/// its use, with no bounds check: a prefetch of any address reads nothing
/// and cannot fault.
#[inline(always)]
fn prefetch_item<T>(items: &[T], i: usize) {
    let p = items.as_ptr().wrapping_add(i) as *const u8;
    prefetch_line(p);
    prefetch_line(p.wrapping_add(std::mem::size_of::<T>().saturating_sub(1)));
}

#[inline(always)]
fn prefetch_line(p: *const u8) {
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
    // SAFETY: a prefetch is a hint: it reads nothing, whatever the address.
    #[cfg(target_arch = "x86_64")]
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p as *const i8)
    };
}

/// Each triangle binned to band `bi`, in drawing order, until `cancel` is
/// set (looked at every `CANCEL_EVERY` triangles). An iterator of its own,
/// not a callback or a chain of adapters (whose `next` LLVM left out of
/// line), so that the whole walk stays inside each run's walk (`walk_run`)
/// and is compiled for its instruction set.
struct InBand<'c> {
    bi: usize,
    chunks: &'c [ChunkWork],
    cancel: &'c AtomicBool,
    /// The chunk and the position in its bin of the next triangle.
    chunk: usize,
    at: usize,
    seen: usize,
}

#[inline(always)]
fn in_band<'c>(bi: usize, chunks: &'c [ChunkWork], cancel: &'c AtomicBool) -> InBand<'c> {
    InBand { bi, chunks, cancel, chunk: 0, at: 0, seen: 0 }
}

impl<'c> Iterator for InBand<'c> {
    type Item = &'c Triangle;

    #[inline(always)]
    fn next(&mut self) -> Option<&'c Triangle> {
        while let Some(work) = self.chunks.get(self.chunk) {
            let bin = &work.bins[self.bi];
            if let Some(&t) = bin.get(self.at) {
                if self.seen % CANCEL_EVERY == 0 && self.cancel.load(Ordering::Relaxed) {
                    return None;
                }
                if let Some(&ahead) = bin.get(self.at + PREFETCH_AHEAD) {
                    prefetch(&work.tris[ahead as usize]);
                }
                self.at += 1;
                self.seen += 1;
                return Some(&work.tris[t as usize]);
            }
            (self.chunk, self.at) = (self.chunk + 1, 0);
        }
        None
    }
}

/// The shader a triangle's pixels are drawn with in the opaque pass.
#[derive(Clone, Copy, PartialEq, Eq)]
enum ShaderKind {
    /// Drawn by the transparent passes instead.
    Transparent,
    Flat,
    Gouraud,
    TexturedFlat,
    TexturedGouraud,
    /// Plain Phong: the one whose pixels wait in the queue (scan.rs `Deferred`).
    Phong,
    Tinted,
    Textured,
    TintedTextured,
}

impl ShaderKind {
    #[inline(always)]
    fn of(tri: &Triangle) -> ShaderKind {
        match tri.mode {
            _ if tri.transparent => ShaderKind::Transparent,
            ShadingMode::Flat if tri.textured => ShaderKind::TexturedFlat,
            ShadingMode::Gouraud if tri.textured => ShaderKind::TexturedGouraud,
            ShadingMode::Flat => ShaderKind::Flat,
            ShadingMode::Gouraud => ShaderKind::Gouraud,
            ShadingMode::Phong | ShadingMode::Auto => match (tri.tinted, tri.textured) {
                (false, false) => ShaderKind::Phong,
                (true, false) => ShaderKind::Tinted,
                (false, true) => ShaderKind::Textured,
                (true, true) => ShaderKind::TintedTextured,
            },
        }
    }
}

/// Walk one band's opaque triangles with the shader of each triangle's mode:
/// chosen once per run of triangles of one shader (a mesh of one material:
/// the band's whole bin), never per pixel; each run's walk compiled for the
/// instruction set `isa` (`walk`).
fn scan_band(bi: usize, band: &mut Band, chunks: &[ChunkWork], ctx: &ShadeContext, cancel: &AtomicBool, isa: Isa) {
    let (phong, tinted) = (PhongShader::<false, false>(ctx), PhongShader::<true, false>(ctx));
    let (textured, both) = (PhongShader::<false, true>(ctx), PhongShader::<true, true>(ctx));
    let (textured_flat, textured_gouraud) = (TexturedShader::<false>(ctx), TexturedShader::<true>(ctx));
    // Plain Phong's lit pixels wait here; lit before any other triangle draws (scan.rs `Deferred`).
    let mut queue = Deferred::new();
    let mut tris = in_band(bi, chunks, cancel);
    let mut next = tris.next();
    while let Some(first) = next {
        let kind = ShaderKind::of(first);
        let (run, q) = (Run { first, rest: &mut tris, kind, isa }, &mut queue);
        // Each walk returns the first triangle past its run.
        next = match kind {
            ShaderKind::Transparent => tris.find(|t| ShaderKind::of(t) != kind),
            ShaderKind::TexturedFlat => walk(run, &textured_flat, band, q),
            ShaderKind::TexturedGouraud => walk(run, &textured_gouraud, band, q),
            ShaderKind::Flat => walk(run, &FlatShader, band, q),
            ShaderKind::Gouraud => walk(run, &GouraudShader, band, q),
            ShaderKind::Phong => walk(run, &phong, band, q),
            ShaderKind::Tinted => walk(run, &tinted, band, q),
            ShaderKind::Textured => walk(run, &textured, band, q),
            ShaderKind::TintedTextured => walk(run, &both, band, q),
        };
    }
}

// Each shader's span loop is a function of its own, called once a run of triangles, not inlined into `scan_band`:
// inlined, every shader made one function of 178 KB for each instruction
// set, which took LLVM 20 minutes of a build to compile on one core, about
// 2 minutes split (docs/profile.md, tenth round).

/// A run of a band's triangles of one shader: `first`, and those of `rest` up to one of another kind.
struct Run<'r, 'c> {
    first: &'c Triangle,
    rest: &'r mut InBand<'c>,
    kind: ShaderKind,
    /// The pass's instruction set.
    isa: Isa,
}

/// Walk `run` with `shader` compiled for the run's instruction set: for
/// AVX-512 only where the shader asks for it (`SpanShader::AVX512`), AVX2
/// otherwise; the triangle after it, if any.
#[inline(always)]
fn walk<'c, S: SpanShader<Triangle>>(run: Run<'_, 'c>, shader: &S, band: &mut Band, queue: &mut Deferred) -> Option<&'c Triangle> {
    let isa = run.isa;
    if S::AVX512 {
        on_isa!(isa, walk_avx512(run, shader, band, queue), walk_avx2(run, shader, band, queue), walk_baseline(run, shader, band, queue))
    } else {
        on_isa!(isa, walk_avx2(run, shader, band, queue), walk_baseline(run, shader, band, queue))
    }
}

/// The run's walk; its queued pixels (plain Phong's) lit at its end, before
/// a triangle of another shader draws.
#[inline(always)]
fn walk_run<'c, S: SpanShader<Triangle>>(run: Run<'_, 'c>, shader: &S, band: &mut Band, queue: &mut Deferred) -> Option<&'c Triangle> {
    let mut tri = run.first;
    let after = loop {
        scan_triangle(tri, shader, band, queue);
        match run.rest.next() {
            Some(t) if ShaderKind::of(t) == run.kind => tri = t,
            after => break after,
        }
    };
    queue.flush(shader, band);
    after
}

#[inline(never)]
fn walk_baseline<'c, S: SpanShader<Triangle>>(run: Run<'_, 'c>, shader: &S, band: &mut Band, queue: &mut Deferred) -> Option<&'c Triangle> {
    walk_run(run, shader, band, queue)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx512f,avx512vl,avx512bw,avx512dq")]
#[inline(never)]
fn walk_avx512<'c, S: SpanShader<Triangle>>(run: Run<'_, 'c>, shader: &S, band: &mut Band, queue: &mut Deferred) -> Option<&'c Triangle> {
    walk_run(run, shader, band, queue)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
fn walk_avx2<'c, S: SpanShader<Triangle>>(run: Run<'_, 'c>, shader: &S, band: &mut Band, queue: &mut Deferred) -> Option<&'c Triangle> {
    walk_run(run, shader, band, queue)
}

/// The transparent passes' span walk of band `bi`'s transparent triangles:
/// back faces into the back layer and front faces into the front one;
/// `first_glass` is the item's first material in the scene's glass table.
fn walk_transparent<'b>(bi: usize, back: &mut Band<'b>, front: &mut Band<'b>, chunks: &[ChunkWork], first_glass: usize, cancel: &AtomicBool) {
    for tri in in_band(bi, chunks, cancel).filter(|t| t.transparent) {
        let surface = Surface { tri, glass: (first_glass + tri.material as usize) as i64 };
        // The normal shader shades at once: the queue stays empty.
        scan_triangle(&surface, &NormalShader, if tri.setup.front { &mut *front } else { &mut *back }, &mut Deferred::new());
    }
}

/// A run of bands drawn by one job, with their transparent layers, and the
/// chunk of set-up triangles it walks them over.
struct Region<'r, 'b> {
    bands: &'r mut [Band<'b>],
    glass: Option<&'r mut [(Band<'b>, Band<'b>)]>,
    work: ChunkWork,
    /// Each band's colour rows until it is cleared (None after): each just
    /// before its first walk, while its rows are written on the core that
    /// draws them and stay in its cache for the walk; those no triangle
    /// touched, after the last mesh.
    unwritten: &'r mut [Option<Unwritten<'b>>],
    /// Per band, the columns its triangles may write depths in
    /// (`NO_COLUMNS` while none): all that the next render of this
    /// size need clear (`SpareDepth`).
    depth_cols: Vec<Range<usize>>,
}

/// A band's depth columns before its first triangle: empty, and reversed so
/// that the first triangle's `min` and `max` replace both ends.
#[allow(clippy::reversed_empty_ranges)]
const NO_COLUMNS: Range<usize> = usize::MAX..0;

/// A band's colour rows, not yet written, and the columns of its depth rows
/// that may not be far (`Band::clear`).
type Unwritten<'b> = (&'b mut [MaybeUninit<u8>], Range<usize>);

/// Clear `band` unless it is: where its colour rows are still `unwritten`.
fn clear_once<'b>(band: &mut Band<'b>, unwritten: &mut Option<Unwritten<'b>>, background: Vec3) {
    if let Some((rgb, stale)) = unwritten.take() {
        band.clear(rgb, stale, background);
    }
}

/// What a mesh's regions share as they draw.
struct Pass<'p> {
    ctx: &'p ShadeContext<'p>,
    /// The scene's background, that bands are cleared to (`clear_once`).
    background: Vec3,
    /// Draw nothing (`RenderSettings::dry_run`).
    dry_run: bool,
    /// The mesh has transparent materials; their first in the scene's glass table.
    glass: Option<usize>,
    isa: Isa,
    cancel: &'p AtomicBool,
}

/// Draw region `region`'s triangles, binned to it as `groups` (the front
/// faces, then the back faces where they are drawn apart; in each, every
/// binning job's list for the region, in drawing order), `CHUNK` at a time
/// (`draw_chunk`). A chunk runs on across the lists' ends: a list's
/// remainder as a chunk of its own would start each band's walk once more
/// for a few triangles. It ends with its group, so that the coarse depth
/// holds every front face before a back face is set up: with chunks across
/// the two, the coarse depth dropped 31,973 of the bunny's triangles at
/// 1080p and two threads, against 32,261 (docs/profile.md, twenty-fifth round).
fn draw_region<'f, L: Iterator<Item = &'f [u32]>>(asm: &Assembly, region: &mut Region, groups: impl Iterator<Item = L>, pass: &Pass) {
    // Made here, by the region's thread, when a mesh first drops hidden
    // triangles: made with the region, serially for every region (a 1 MB
    // fill at 1080p), it kept one of two threads waiting for about 0.12 ms
    // of the bunny's frame (docs/profile.md, twenty-fourth round).
    if asm.occlusion && region.work.coarse.is_empty() {
        region.work.coarse = CoarseDepth::new(region.bands.iter().map(|b| b.rows), region.bands[0].width);
    }
    let mut faces = std::mem::take(&mut region.work.faces);
    faces.clear();
    'groups: for group in groups {
        for mut list in group {
            while !list.is_empty() {
                let (now, rest) = list.split_at((CHUNK - faces.len()).min(list.len()));
                faces.extend_from_slice(now);
                list = rest;
                if faces.len() == CHUNK {
                    if !draw_chunk(asm, region, &faces, pass) {
                        break 'groups;
                    }
                    faces.clear();
                }
            }
        }
        if !faces.is_empty() {
            if !draw_chunk(asm, region, &faces, pass) {
                break;
            }
            faces.clear();
        }
    }
    region.work.faces = faces;
}

/// Set up triangles `faces` of the region, walk each band they touch with
/// the span loop compiled for `isa`, then the transparent layers; false,
/// drawing nothing, once the render is cancelled.
fn draw_chunk(asm: &Assembly, region: &mut Region, faces: &[u32], pass: &Pass) -> bool {
    if pass.cancel.load(Ordering::Relaxed) {
        return false;
    }
    set_up_chunk(asm, faces, &mut region.work, pass.isa);
    let chunk = std::slice::from_ref(&region.work);
    if !pass.dry_run {
        // Only the bands the chunk touches: a walk's start costs more than an empty bin's test.
        for k in (0..region.bands.len()).filter(|&k| !region.work.bins[k].is_empty()) {
            let band = &mut region.bands[k];
            clear_once(band, &mut region.unwritten[k], pass.background);
            // Here, not as setup bins each triangle: there the two comparisons
            // cost setup 2.7% more instructions (docs/profile.md, twenty-sixth round).
            let cols = &mut region.depth_cols[k];
            for &i in &region.work.bins[k] {
                let (first, last) = region.work.tris[i as usize].setup.coverage.columns();
                (cols.start, cols.end) = (cols.start.min(first), cols.end.max(last + 1));
            }
            scan_band(k, band, chunk, pass.ctx, pass.cancel, pass.isa);
        }
    }
    if let (Some(first_glass), Some(layers)) = (pass.glass, region.glass.as_deref_mut()) {
        for (k, (back, front)) in layers.iter_mut().enumerate() {
            walk_transparent(k, back, front, chunk, first_glass, pass.cancel);
        }
    }
    if asm.occlusion && !pass.dry_run {
        // The tiles the chunk wrote, now that the walks are done with it.
        let coarse = &mut region.work.coarse;
        on_isa!(pass.isa, coarse.update_avx2(region.bands), coarse.update(region.bands));
    }
    true
}

/// Whether none of an item's back faces can be seen, so that culling them
/// changes nothing: its mesh is a closed surface wound outwards
/// (`Mesh::is_closed`), opaque (the refraction passes draw back faces), and
/// its bounding sphere lies wholly beyond the near plane, so that every
/// pixel's ray starts outside it and meets a front face before any back face.
/// Half a closed mesh's triangles then skip set-up and the depth test.
/// A back face drawn would lose an exact tie with the front face over it
/// (front faces are drawn first); one whose depth rounds nearer than the
/// front face's, at a silhouette, may win a pixel that culling gives to the
/// front face.
fn hidden_back_faces(mesh: &Mesh, posed: &Posed, materials: &[Material], camera: &Camera) -> bool {
    let (centre, radius) = posed.sphere;
    let depth = -(camera.view() * centre.as_dvec3().extend(1.0)).z;
    depth - radius as f64 > camera.near && materials.iter().all(|m| m.glass.is_none()) && mesh.is_closed()
}

/// The materials an item is drawn with: its own, the mesh's, or the default.
fn item_materials<'a>(item: &'a SceneItem, default: &'a [Material]) -> &'a [Material] {
    match &item.material {
        Some(m) => std::slice::from_ref(m),
        None if !item.mesh.materials.is_empty() => &item.mesh.materials,
        None => default,
    }
}

/// Draw the frame and hand it to `finish`: `outputs::finish`, or for
/// supersampling that and the reduction (the arguments are `outputs::finish`'s).
fn render_in_pool(scene: &Scene, camera: &Camera, settings: &RenderSettings, cancel: &AtomicBool, finish: impl FnOnce(&mut Frame, &RenderSettings, &[f32], Option<Vec<f32>>, Option<&[f32]>, &[outputs::Instance])) -> Result<Frame> {
    let (width, height) = (settings.width as usize, settings.height as usize);
    let default_material = [Material::default()];
    // The scene's materials, items' tables one after another, by their glass.
    let glasses: Vec<Option<Glass>> = scene.items.iter().flat_map(|i| item_materials(i, &default_material).iter().map(|m| m.glass)).collect();
    let has_glass = glasses.iter().any(Option::is_some) && !settings.dry_run;
    // The transparent passes read the opaque pass's colour and view depth.
    let (want_linear, want_depth) = (settings.linear, settings.depth);
    let settings = &RenderSettings { linear: want_linear || has_glass, depth: want_depth || has_glass, ..settings.clone() };
    let mut layers = has_glass.then(|| [Layer::new(width * height), Layer::new(width * height)]);
    let pixels = width * height;
    // The colour, written band by band as each is cleared (`Band::clear`).
    let mut rgb: Vec<u8> = Vec::with_capacity(3 * pixels);
    // The depth buffer of an earlier render, cleared by the bands like a new
    // one; of a render of this size, only in the columns it may have written.
    let spare = std::mem::take(&mut *SPARE_ZBUF.lock().unwrap_or_else(|e| e.into_inner()));
    let band_count = height.div_ceil(BAND_ROWS);
    let stale = if spare.zbuf.len() == pixels && spare.width == width && spare.stale.len() == band_count { spare.stale } else { vec![0..width; band_count] };
    let mut zbuf = spare.zbuf;
    zbuf.resize(pixels, 0.0);
    let mut depth_cols = Vec::with_capacity(band_count);
    // Zeroed allocations (fresh pages, or a memset of reused ones); the bands clear them in parallel.
    let mut linear = settings.linear.then(|| vec![0f32; 3 * pixels]);
    let mut depth = settings.depth.then(|| vec![0f32; pixels]);
    // The barycentrics of mirrored instances and the normal map are finished from the ids (outputs.rs).
    let from_ids = settings.bary || settings.normals;
    let mut ids = (settings.ids || from_ids).then(|| vec![0i64; pixels]);
    let mut bary = from_ids.then(|| vec![0f32; 3 * pixels]);
    let mut colour = (settings.srgb || settings.rgb16 || settings.samples > 1).then(|| vec![0f32; 3 * pixels]);
    // Per instance: its first triangle id, and where the normal map needs it, its posed vertices.
    let mut instances: Vec<outputs::Instance> = Vec::with_capacity(scene.items.len());
    let mut report = Vec::with_capacity(scene.items.len());
    let total: usize = scene.items.iter().map(|i| i.mesh.indices.len()).sum();
    let mut error_bounds = settings.error_bounds.then(|| vec![f32::NAN; 2 * total]);
    {
        let rows = BAND_ROWS * width;
        let mut lin = linear.as_deref_mut().map(|l| l.chunks_mut(3 * rows));
        let mut dep = depth.as_deref_mut().map(|d| d.chunks_mut(rows));
        let mut id = ids.as_deref_mut().map(|d| d.chunks_mut(rows));
        let mut bar = bary.as_deref_mut().map(|d| d.chunks_mut(3 * rows));
        let mut col = colour.as_deref_mut().map(|d| d.chunks_mut(3 * rows));
        let mut unwritten: Vec<Option<Unwritten>> = rgb.spare_capacity_mut()[..3 * pixels].chunks_mut(3 * rows).zip(stale).map(Some).collect();
        let mut bands: Vec<Band> = zbuf
            .chunks_mut(rows)
            .enumerate()
            .map(|(i, zbuf)| Band {
                y0: i * BAND_ROWS,
                rows: zbuf.len() / width,
                width,
                rgb: &mut [],
                zbuf,
                linear: lin.as_mut().and_then(|it| it.next()),
                depth: dep.as_mut().and_then(|it| it.next()),
                ids: id.as_mut().and_then(|it| it.next()),
                bary: bar.as_mut().and_then(|it| it.next()),
                colour: col.as_mut().and_then(|it| it.next()),
            })
            .collect();
        let mut glass_bands: Option<Vec<(Band, Band)>> = layers.as_mut().map(|[back, front]| back.bands(width, BAND_ROWS).into_iter().zip(front.bands(width, BAND_ROWS)).collect());
        let mut first_glass = 0;
        let local = settings.local_viewer.unwrap_or(camera.is_perspective());
        let viewer = if local { Viewer::Local(camera.eye.as_vec3()) } else { Viewer::Infinite(camera.back_axis()) };
        let view = camera.view();
        let proj = camera.projection_matrix(width as f64 / height as f64);
        let planes = ClipPlanes::new(settings.width, settings.height);
        let isa = settings.isa.unwrap_or_else(Isa::detect);
        // Every triangle's mode and bounds are wanted of auto's choice and of
        // the error bounds: there no triangle is dropped unseen.
        let coarse = settings.shading != ShadingMode::Auto && !settings.error_bounds;
        // One region for one thread (nothing to balance, nothing set up
        // twice); otherwise `REGIONS_PER_THREAD` for each.
        let threads = rayon::current_num_threads();
        let per_region = if threads == 1 { bands.len() } else { bands.len().div_ceil(REGIONS_PER_THREAD * threads) }.max(1);
        let mut glass_runs = glass_bands.as_mut().map(|g| g.chunks_mut(per_region));
        let mut regions: Vec<Region> = bands
            .chunks_mut(per_region)
            .zip(unwritten.chunks_mut(per_region))
            .enumerate()
            .map(|(r, (run, unwritten))| Region { work: ChunkWork::new(r * per_region, run.len()), unwritten, depth_cols: vec![NO_COLUMNS; run.len()], bands: run, glass: glass_runs.as_mut().and_then(|it| it.next()) })
            .collect();
        // Each band's region, looked up by binning: its two divisions a
        // triangle by the region's rows held 13% of binning's samples (Zen 2
        // divides in 14 to 45 cycles; docs/profile.md, twenty-seventh round).
        let region_of_band: Vec<usize> = (0..band_count).map(|b| b / per_region).collect();
        // Per binning job, per region, the job's triangles that may cover the region's rows.
        let mut bins: Vec<Vec<Vec<u32>>> = Vec::new();
        let regions_len = regions.len();
        let mut first_id = 0u32;
        for item in &scene.items {
            let mesh = &*item.mesh;
            let posed = pose(mesh, &item.transform).map_err(Error::Invalid)?;
            // Model no more than the mesh needs: lights that cannot reach its bounding sphere are left out.
            let (centre, radius) = posed.sphere;
            let mut mesh_report = MeshReport { triangles: mesh.indices.len(), ..Default::default() };
            let mut kept = Vec::with_capacity(scene.lights.len());
            for (i, light) in scene.lights.iter().enumerate() {
                match reaches(light, centre, radius) {
                    Ok(()) => {
                        kept.push(light.clone());
                        mesh_report.lights_kept.push(i);
                    }
                    Err(why) => mesh_report.lights_culled.push((i, why.to_string())),
                }
            }
            let lights = Lights { global_ambient: scene.ambient, lights: kept };
            let materials = item_materials(item, &default_material);
            let ctx = ShadeContext { materials, lights: &lights, model: settings.specular, viewer, two_sided: settings.two_sided };
            let overridden = item.material.is_some();
            mesh_report.hidden_back_faces_culled = !settings.cull_back_faces && hidden_back_faces(mesh, &posed, materials, camera);
            let cull = settings.cull_back_faces || mesh_report.hidden_back_faces_culled;
            let mut verts = vertex::transform(&posed.positions, &view, &proj, &planes, settings.width, settings.height, isa);
            let glass = materials.iter().any(|m| m.glass.is_some());
            // The assembly but for its vertices: binning reads them as
            // transformed, setup as lit (Gouraud lights them between).
            let unlit = Vertices::default();
            let assembly = Assembly { mesh, posed: &posed, verts: &unlit, ctx: &ctx, mode: settings.shading, planes, settings, overridden, first_id, cull, occlusion: coarse && !glass && !cull, large: mesh.indices.len() >= LARGE_MESH };
            let gouraud = settings.shading == ShadingMode::Gouraud;
            // Where back faces are culled, Gouraud lights only the vertices
            // of triangles that binning keeps: framed by `Camera::fit`, 72%
            // of the 306,176-triangle sphere's vertices and 49% of the
            // Armadillo's lie on back faces alone. Marked by binning, so not
            // where a single region takes every triangle unbinned.
            let mark = gouraud && cull && regions_len > 1;
            let used: Vec<AtomicBool> = if mark { (0..posed.positions.len()).map(|_| AtomicBool::new(false)).collect() } else { Vec::new() };
            let n = mesh.indices.len();
            // Where back faces are drawn, a mesh's front faces are drawn
            // before its back faces, each in mesh order. A back face then
            // meets the depth that the front faces over it have written, and
            // the coarse depth drops it unseen (the bunny at 1080p, two
            // threads: 32,160 of the 68,688 triangles on screen, against
            // 25,530 in mesh order); and a back face that ties in depth with
            // the front face over it loses the tie, as where back faces are
            // culled. Binning puts the back faces in lists of their own,
            // after the front faces'.
            let fronts_first = !cull;
            let lists = if fronts_first { 2 } else { 1 };
            // Bin the triangles to the regions their rows fall in; a single
            // region takes every triangle unbinned (`prepare` culls), unless
            // front faces go first.
            let asm = Assembly { verts: &verts, ..assembly };
            let bin_job = n.div_ceil(BIN_JOBS_PER_THREAD * threads).clamp(*BIN_JOB.start(), *BIN_JOB.end());
            bins.resize_with(n.div_ceil(bin_job), Vec::new);
            bins.par_iter_mut().enumerate().for_each(|(j, job)| {
                job.resize_with(lists * regions_len, Vec::new);
                job.iter_mut().for_each(Vec::clear);
                let faces = j * bin_job..((j + 1) * bin_job).min(n);
                if regions_len == 1 && !fronts_first {
                    job[0].extend(faces.map(|f| f as u32));
                    return;
                }
                for f in faces {
                    if f + CORNERS_AHEAD < n {
                        asm.prefetch_corners(f + CORNERS_AHEAD, false);
                    }
                    if let Some((first, last, front)) = asm.rows(f) {
                        let list = if front || !fronts_first { 0 } else { regions_len };
                        for r in region_of_band[first as usize / BAND_ROWS]..=region_of_band[last as usize / BAND_ROWS] {
                            job[list + r].push(f as u32);
                        }
                        if mark {
                            asm.corner_indices(f).into_iter().for_each(|i| used[i].store(true, Ordering::Relaxed));
                        }
                    }
                }
            });
            // Gouraud lights every vertex once (`mark`: those used); auto
            // lights only the corners of the triangles it draws in Gouraud
            // (usually far fewer), at setup. The backs only where back faces
            // are drawn, lit from behind.
            if gouraud {
                let (back, ids) = (ctx.two_sided && !cull, (!overridden).then_some(&mesh.material_ids[..]));
                vertex::light_vertices(&mut verts, &posed.positions, &posed.normals, mesh.colours.as_deref(), &mesh.indices, &ctx, ids, back, mark.then_some(&used[..]), isa);
            }
            let asm = Assembly { verts: &verts, ..assembly };
            let jobs = &bins[..];
            let pass = Pass { ctx: &ctx, background: scene.background, dry_run: settings.dry_run, glass: glass.then_some(first_glass), isa, cancel };
            // Region r's groups of lists: each job's front faces (or all its faces), then each job's back faces.
            let region_groups = |r: usize| (0..lists).map(move |l| jobs.iter().map(move |job| &job[l * regions_len + r][..]));
            // Regions are drawn largest first (by their triangles), each
            // taken whole by the next thread free (`par_bridge` hands them
            // out in order): the last to finish is then a small one. In
            // index order, rayon's halving of the range gave one of two
            // threads the lower four of eight regions, with 57% of the bunny's
            // triangles seen at 1080p, and the other idled for about a fifth
            // of the frame (docs/profile.md, twenty-fourth round).
            let mut order: Vec<(usize, &mut Region)> = regions.iter_mut().enumerate().collect();
            order.sort_by_cached_key(|&(r, _)| std::cmp::Reverse(region_groups(r).flatten().map(<[u32]>::len).sum::<usize>()));
            order.into_iter().par_bridge().for_each(|(r, region)| draw_region(&asm, region, region_groups(r), &pass));
            if cancel.load(Ordering::Relaxed) {
                return Err(Error::Cancelled);
            }
            for work in regions.iter_mut().map(|r| &mut r.work) {
                for (total, d) in mesh_report.drawn.iter_mut().zip(work.drawn) {
                    *total += d;
                }
                if let Some(all) = error_bounds.as_mut() {
                    for (id, b) in &work.bounds {
                        all[2 * *id as usize] = b.flat;
                        all[2 * *id as usize + 1] = b.gouraud;
                    }
                }
                mesh_report.occluded += work.occluded;
                (work.drawn, work.bounds, work.occluded) = ([0; 3], Vec::new(), 0);
            }
            vertex::recycle(verts);
            let mirror = posed.mirror;
            instances.push(outputs::Instance { first_id, mesh, mirror, posed: settings.normals.then_some(posed) });
            first_glass += materials.len();
            first_id += n as u32;
            report.push(mesh_report);
        }
        regions.par_iter_mut().for_each(|r| r.bands.iter_mut().zip(r.unwritten.iter_mut()).for_each(|(band, rgb)| clear_once(band, rgb, scene.background)));
        depth_cols.extend(regions.iter().flat_map(|r| r.depth_cols.iter().map(|c| if c.start < c.end { c.clone() } else { 0..0 })));
    }
    // SAFETY: the line above cleared every band not cleared before, writing
    // its colour rows (`Band::clear`), and the bands are the frame's rows:
    // all 3 * pixels bytes are written. An error returns before, with the
    // colour left empty.
    unsafe { rgb.set_len(3 * pixels) };
    // A band may have stopped early on the flag: never return a partial image.
    if cancel.load(Ordering::Relaxed) {
        return Err(Error::Cancelled);
    }
    if let (Some([back, front]), Some(lin), Some(view_depth)) = (&layers, linear.as_mut(), depth.as_ref()) {
        let background = Environment::Solid(scene.background);
        let opaque_colour = lin.clone();
        let resolve = Resolve {
            camera,
            environment: scene.environment.as_ref().unwrap_or(&background),
            glasses: &glasses,
            refraction: settings.refraction,
            back,
            front,
            opaque_colour: &opaque_colour,
            opaque_z: &zbuf,
            opaque_depth: view_depth,
        };
        resolve.draw(width, height, &mut rgb, lin, colour.as_deref_mut());
    }
    if !want_linear {
        linear = None;
    }
    if !want_depth {
        depth = None;
    }
    let mut frame = Frame { width: settings.width, height: settings.height, rgb, linear, depth, ids, report, error_bounds, ..Default::default() };
    finish(&mut frame, settings, &zbuf, bary, colour.as_deref(), &instances);
    if zbuf.capacity() <= SPARE_ZBUF_PIXELS {
        *SPARE_ZBUF.lock().unwrap_or_else(|e| e.into_inner()) = SpareDepth { zbuf, width, stale: depth_cols };
    }
    Ok(frame)
}

/// The depth buffer kept from one render for the next, up to `SPARE_ZBUF_PIXELS`
/// (32 MB). A new buffer arrives zeroed by one thread's memset (the allocator
/// hands back freed memory), which the bands' parallel clear then overwrites.
static SPARE_ZBUF: Mutex<SpareDepth> = Mutex::new(SpareDepth { zbuf: Vec::new(), width: 0, stale: Vec::new() });

/// A depth buffer left by a render `width` pixels wide: far (1) but in the
/// columns `stale[b]` of each band `b` (`Region::depth_cols`), which a
/// render of the same size clears and no more (`Band::clear`). Taken by
/// one render at a time: a render beside it gets an empty one.
#[derive(Default)]
struct SpareDepth {
    zbuf: Vec<f32>,
    width: usize,
    stale: Vec<Range<usize>>,
}
const SPARE_ZBUF_PIXELS: usize = 1 << 23;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Projection;
    use crate::light::LightColours;

    fn flat_white() -> Material {
        Material::new("white", Vec3::ZERO, Vec3::ZERO, Vec3::ZERO, Vec3::ONE, 0.0).unwrap()
    }

    fn scene_of(mesh: Mesh) -> Scene {
        Scene { items: vec![SceneItem { mesh: Arc::new(mesh), material: Some(flat_white()), transform: Transform::IDENTITY }], ..Default::default() }
    }

    fn settings(w: u32, h: u32) -> RenderSettings {
        RenderSettings { width: w, height: h, shading: ShadingMode::Flat, depth: true, ..Default::default() }
    }

    fn camera(eye: DVec3, target: DVec3, fov: f64, near: f64) -> Camera {
        Camera::new(eye, target, DVec3::Y, Projection::Perspective { fov_y: fov }, near, 100.0).unwrap()
    }

    #[test]
    fn perspective_correct_depth_on_a_slanted_plane_matches_the_ray() {
        // A large plane tilted 80 degrees away from the viewer: screen-linear
        // interpolation would be badly wrong here.
        let tilt = 80f32.to_radians();
        let (s, c) = (tilt.sin(), tilt.cos());
        let corner = |u: f32, v: f32| Vec3::new(u, v * c, -v * s);
        let p = vec![corner(-2.0, -0.5), corner(2.0, -0.5), corner(2.0, 30.0), corner(-2.0, 30.0)];
        let mesh = Mesh::new(p, vec![[0, 1, 2], [0, 2, 3]], None, None).unwrap();
        let cam = camera(DVec3::new(0.0, 0.5, 3.0), DVec3::new(0.0, 0.5, 0.0), 60.0, 0.1);
        let (w, h) = (64u32, 64u32);
        let f = render(&scene_of(mesh), &cam, &settings(w, h), &AtomicBool::new(false)).unwrap();
        let depth = f.depth.unwrap();
        let normal = Vec3::new(0.0, s, c).as_dvec3();
        let (mut checked, mut worst, mut sum) = (0, 0.0f64, 0.0f64);
        for y in 0..h {
            for x in 0..w {
                let d = depth[(y * w + x) as usize];
                if !d.is_finite() {
                    continue;
                }
                // The ray through the pixel centre in view space, scaled to unit -z.
                let half = (30f64).to_radians().tan();
                let dir_view = DVec3::new(((x as f64 + 0.5) / w as f64 * 2.0 - 1.0) * half, (1.0 - (y as f64 + 0.5) / h as f64 * 2.0) * half, -1.0);
                let inv_view = cam.view().inverse();
                let dir = inv_view.transform_vector3(dir_view);
                let t = -(cam.eye.dot(normal)) / dir.dot(normal);
                let err = ((d as f64) - t).abs() / t;
                worst = worst.max(err);
                sum += err;
                checked += 1;
            }
        }
        assert!(checked > 500, "{checked}");
        // The vertices are snapped to 1/256 pixel, which moves the rasterised
        // plane: on this slant depth changes by up to ~20% a pixel, so 1/512
        // pixel is up to 4e-4 relative. Screen-linear interpolation would be
        // off by tens of percent in the far half.
        let mean = sum / checked as f64;
        assert!(worst < 1e-3 && mean < 1e-4, "relative depth error: worst {worst}, mean {mean}");
    }

    #[test]
    fn near_plane_clipping_draws_nothing_from_behind() {
        // A triangle running from in front of the camera to far behind it.
        let p = vec![Vec3::new(-1.0, -0.2, -2.0), Vec3::new(1.0, -0.2, -2.0), Vec3::new(0.0, -0.2, 50.0)];
        let mesh = Mesh::new(p, vec![[0, 1, 2]], None, None).unwrap();
        let cam = camera(DVec3::ZERO, DVec3::new(0.0, 0.0, -1.0), 90.0, 0.5);
        let f = render(&scene_of(mesh), &cam, &settings(32, 32), &AtomicBool::new(false)).unwrap();
        let depth = f.depth.unwrap();
        // y = -0.2 below the eye: everything drawn is in the lower half, and at depth >= near.
        for (i, d) in depth.iter().enumerate() {
            if d.is_finite() {
                assert!(i / 32 >= 16, "pixel {i} drawn in the upper half");
                assert!(*d >= 0.5 - 1e-4, "depth {d} is before the near plane");
            }
        }
        assert!(depth.iter().filter(|d| d.is_finite()).count() > 50);
    }

    #[test]
    fn a_kept_depth_buffer_is_far_wherever_the_next_render_reads_it() {
        // A wall over the whole frame, then a small quad behind where the
        // wall was: the second render reuses the first's depth buffer
        // (`SpareDepth`) and clears only the columns the wall touched. Had
        // it cleared too few, the wall's depths would hide the quad and
        // show in the alpha and depth outputs. A size no other test
        // renders, so that the buffer is the wall's, unless a render beside
        // it took it (then it is new, and checks less).
        let (w, h) = (83u32, 61u32);
        let cam = camera(DVec3::new(0.0, 0.0, 3.0), DVec3::ZERO, 45.0, 0.1);
        let quad = |p: Vec<Vec3>| scene_of(Mesh::new(p, vec![[0, 1, 2], [0, 2, 3]], None, None).unwrap());
        let wall = quad(vec![Vec3::new(-9.0, -9.0, 1.0), Vec3::new(9.0, -9.0, 1.0), Vec3::new(9.0, 9.0, 1.0), Vec3::new(-9.0, 9.0, 1.0)]);
        let small = quad(vec![Vec3::new(0.3, -0.2, 0.0), Vec3::new(0.9, -0.2, 0.0), Vec3::new(0.9, 0.4, 0.0), Vec3::new(0.3, 0.4, 0.0)]);
        let s = RenderSettings { alpha: true, ..settings(w, h) };
        let draw = |scene: &Scene| render(scene, &cam, &s, &AtomicBool::new(false)).unwrap();
        let after_small = { draw(&small); draw(&small) };
        let covered = after_small.alpha.as_ref().unwrap().iter().filter(|&&a| a == 255).count();
        assert!(covered > 100 && covered < (w * h / 4) as usize, "{covered} pixels covered");
        for _ in 0..3 {
            assert!(draw(&wall).alpha.unwrap().iter().all(|&a| a == 255), "the wall covers the frame");
            let after_wall = draw(&small);
            assert_eq!(after_wall.rgb, after_small.rgb);
            assert_eq!(after_wall.alpha, after_small.alpha);
            let bits = |f: &Frame| f.depth.as_ref().unwrap().iter().map(|d| d.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&after_wall), bits(&after_small));
        }
    }

    #[test]
    fn same_image_for_any_thread_count() {
        let mesh = crate::shapes::uv_sphere(1.0, 48, 24).unwrap();
        let mut scene = scene_of(mesh);
        scene.items[0].material = None;
        scene.lights.push(Light::directional(Vec3::new(-1.0, -1.0, -1.0), LightColours { ambient: Vec3::ZERO, diffuse: Vec3::ONE, specular: Vec3::ONE }).unwrap());
        let cam = camera(DVec3::new(0.0, 0.0, 3.0), DVec3::ZERO, 45.0, 0.1);
        let mut s = RenderSettings { width: 97, height: 71, linear: true, depth: true, ..Default::default() };
        s.threads = Some(1);
        let one = render(&scene, &cam, &s, &AtomicBool::new(false)).unwrap();
        s.threads = Some(3);
        let three = render(&scene, &cam, &s, &AtomicBool::new(false)).unwrap();
        assert_eq!(one.rgb, three.rgb);
        assert_eq!(one.linear, three.linear);
        assert_eq!(one.depth.unwrap().iter().map(|d| d.to_bits()).collect::<Vec<_>>(), three.depth.unwrap().iter().map(|d| d.to_bits()).collect::<Vec<_>>());
    }

    #[test]
    fn regions_draw_what_one_region_draws() {
        // Threads > 1 split the frame into regions that set up, each, the
        // triangles that may cover their rows (`draw_region`). Here triangles
        // span regions, cross the near plane (0.7 from the eye, the surface
        // 0.64), leave the image, and auto chooses modes: the image, the
        // ids, every triangle's error bounds and the counts by mode must be
        // those of one region, bit for bit (tolerance 0: the same setup).
        let mesh = crate::shapes::uv_sphere(1.0, 128, 64).unwrap();
        let mut scene = scene_of(mesh);
        scene.items[0].material = None;
        let colours = LightColours { ambient: Vec3::ZERO, diffuse: Vec3::ONE, specular: Vec3::ONE };
        scene.lights.push(Light::point(Vec3::new(0.5, 1.0, 2.0), crate::light::Attenuation::NONE, None, colours).unwrap());
        let cam = camera(DVec3::new(0.3, 0.2, 1.6), DVec3::ZERO, 60.0, 0.7);
        let frame = |threads| {
            let s = RenderSettings { width: 123, height: 301, shading: ShadingMode::Auto, linear: true, depth: true, ids: true, error_bounds: true, threads: Some(threads), ..Default::default() };
            render(&scene, &cam, &s, &AtomicBool::new(false)).unwrap()
        };
        let one = frame(1);
        // From Python, with its default point light there, this view draws 4,913 triangles, 4,799 flat.
        let drawn: u64 = one.report[0].drawn.iter().sum();
        assert!(drawn > 1000, "{:?}", one.report[0].drawn);
        let bits = |v: &Option<Vec<f32>>| v.as_ref().unwrap().iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for threads in [2, 3, 16] {
            let many = frame(threads);
            assert_eq!(one.rgb, many.rgb, "threads={threads}");
            assert_eq!(one.ids, many.ids, "threads={threads}");
            assert_eq!(bits(&one.linear), bits(&many.linear), "threads={threads}");
            assert_eq!(bits(&one.depth), bits(&many.depth), "threads={threads}");
            assert_eq!(bits(&one.error_bounds), bits(&many.error_bounds), "threads={threads}");
            assert_eq!(one.report, many.report, "threads={threads}");
        }
    }

    #[test]
    fn every_instruction_set_draws_the_same_bits() {
        // Tolerance 0: the lanes fuse nothing, so the SSE2, AVX2 and AVX-512
        // builds of the vertex stage, setup and the span loop round
        // identically, in every mode (tests/test_simd.py checks the same
        // through RASTER_SIMD from Python); every set draws. The
        // second torus has more than `vertex::PARALLEL_MIN`
        // vertices (its vertex stage runs in parallel runs), and is lit
        // two-sided (its back colours reach no pixel of a closed torus:
        // `vertex`'s own test compares them).
        for (segments, rings, two_sided) in [(40, 20, false), (100, 50, true)] {
            let mesh = crate::shapes::torus(1.0, 0.4, segments, rings).unwrap();
            assert_eq!(mesh.positions.len() >= vertex::PARALLEL_MIN, two_sided, "{segments} x {rings}");
            let mut scene = scene_of(mesh);
            scene.items[0].material = Some(Material::new("m", Vec3::splat(0.2), Vec3::new(0.7, 0.5, 0.3), Vec3::splat(0.6), Vec3::ZERO, 57.0).unwrap());
            let colours = LightColours { ambient: Vec3::ZERO, diffuse: Vec3::ONE, specular: Vec3::ONE };
            scene.lights.push(Light::point(Vec3::new(2.0, 3.0, 4.0), crate::light::Attenuation::NONE, None, colours).unwrap());
            let cam = camera(DVec3::new(0.5, 2.0, 3.0), DVec3::ZERO, 45.0, 0.1);
            for shading in [ShadingMode::Flat, ShadingMode::Gouraud, ShadingMode::Phong, ShadingMode::Auto] {
                let frame = |isa| {
                    let s = RenderSettings { width: 90, height: 70, shading, linear: true, depth: true, two_sided, isa: Some(isa), ..Default::default() };
                    render(&scene, &cam, &s, &AtomicBool::new(false)).unwrap()
                };
                let base = frame(Isa::Baseline);
                // Every set: one the CPU lacks is lowered to the best it has (`Isa::supported`), and draws the same.
                for isa in [Isa::Avx2, Isa::Avx512] {
                    let other = frame(isa);
                    assert_eq!(base.rgb, other.rgb, "{shading:?}, {segments} x {rings}, {isa:?}");
                    let bits = |v: &Option<Vec<f32>>| v.as_ref().unwrap().iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&base.linear), bits(&other.linear), "{shading:?}, {segments} x {rings}, {isa:?}");
                    assert_eq!(bits(&base.depth), bits(&other.depth), "{shading:?}, {segments} x {rings}, {isa:?}");
                }
            }
        }
    }

    #[test]
    fn queued_phong_pixels_land_in_drawing_order() {
        // A far quad, then a near one over part of it, in one mesh: the near quad's
        // pixels are queued after the far one's (or, with a second material, the
        // queue is lit in between), so where they overlap the near quad must win,
        // exactly as drawn alone. And the same with the near quad flat (not queued).
        // Large quads, and quads of a few pixels (both in one queue of eight).
        for size in [1.0f32, 0.08] {
            let quad = |z: f32, x0: f32| [Vec3::new(x0, -size, z), Vec3::new(x0 + 1.5 * size, -size, z), Vec3::new(x0 + 1.5 * size, size, z), Vec3::new(x0, size, z)];
            let (far, near) = (quad(-0.5, -1.2 * size), quad(0.5, -0.4 * size));
            let faces = |o: u32| [[o, o + 1, o + 2], [o, o + 2, o + 3]];
            let both = |materials: Vec<u32>| {
                let p = far.iter().chain(&near).copied().collect();
                Mesh::new(p, faces(0).into_iter().chain(faces(4)).collect(), Some(vec![Vec3::Z; 8]), None).unwrap().with_materials(
                    vec![Material::new("a", Vec3::splat(0.1), Vec3::new(0.8, 0.3, 0.2), Vec3::splat(0.5), Vec3::ZERO, 20.0).unwrap(), Material::new("b", Vec3::splat(0.1), Vec3::new(0.2, 0.4, 0.9), Vec3::splat(0.5), Vec3::ZERO, 40.0).unwrap()],
                    materials,
                ).unwrap()
            };
            let alone = |materials: Vec<u32>| {
                Mesh::new(near.to_vec(), faces(0).to_vec(), Some(vec![Vec3::Z; 4]), None).unwrap().with_materials(both(vec![0; 4]).materials.clone(), materials).unwrap()
            };
            let colours = LightColours { ambient: Vec3::ZERO, diffuse: Vec3::ONE, specular: Vec3::ONE };
            let cam = camera(DVec3::new(0.0, 0.0, 4.0), DVec3::ZERO, 50.0, 0.1);
            let draw = |mesh: Mesh, shading| {
                let mut scene = Scene { items: vec![SceneItem { mesh: Arc::new(mesh), material: None, transform: Transform::IDENTITY }], ..Default::default() };
                scene.lights.push(Light::point(Vec3::new(1.0, 2.0, 3.0), crate::light::Attenuation::NONE, None, colours).unwrap());
                render(&scene, &cam, &RenderSettings { width: 96, height: 64, shading, linear: true, depth: true, ..Default::default() }, &AtomicBool::new(false)).unwrap()
            };
            for (materials, shading) in [(vec![0, 0, 0, 0], ShadingMode::Phong), (vec![0, 0, 1, 1], ShadingMode::Phong), (vec![0, 0, 1, 1], ShadingMode::Flat)] {
                let (whole, front) = (draw(both(materials.clone()), shading), draw(alone(materials[2..].to_vec()), shading));
                let depth = front.depth.as_ref().unwrap();
                let covered: Vec<usize> = (0..depth.len()).filter(|&i| depth[i].is_finite()).collect();
                assert!(covered.len() > if size < 0.1 { 4 } else { 500 }, "{}", covered.len());
                for &i in &covered {
                    assert_eq!(whole.rgb[3 * i..3 * i + 3], front.rgb[3 * i..3 * i + 3], "{materials:?} {shading:?} pixel {i}");
                    assert_eq!(whole.linear.as_ref().unwrap()[3 * i..3 * i + 3], front.linear.as_ref().unwrap()[3 * i..3 * i + 3]);
                }
            }
        }
    }

    #[test]
    fn queued_phong_pixels_of_overlapping_triangles_land_in_drawing_order() {
        // A far triangle, then a near one, placed at random in an image of one
        // band (16 rows): the far one's last pixels wait in one of the queues
        // (scattered pixels, or a whole step) while the near one's first pixels,
        // often over them, go into the other. Each pixel's colour must be that of
        // the triangle the id buffer names, bit for bit as it draws alone: a
        // queue lit out of order leaves the far triangle's colour under the near
        // one's id.
        let mut rng = crate::test_rng::XorShift(0x2545f4914f6cdd1d);
        let mut next = move || rng.unit_f32();
        let colours = LightColours { ambient: Vec3::ZERO, diffuse: Vec3::ONE, specular: Vec3::ONE };
        // One world unit a pixel: x in [-32, 32], y in [-8, 8].
        let cam = Camera::new(DVec3::new(0.0, 0.0, 10.0), DVec3::ZERO, DVec3::Y, Projection::Orthographic { height: 16.0 }, 0.1, 100.0).unwrap();
        let draw = |p: &[Vec3], n: &[Vec3]| {
            let faces = (0..p.len() as u32 / 3).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect();
            let mesh = Mesh::new(p.to_vec(), faces, Some(n.to_vec()), None).unwrap();
            let mut scene = Scene { items: vec![SceneItem { mesh: Arc::new(mesh), material: None, transform: Transform::IDENTITY }], ..Default::default() };
            scene.lights.push(Light::point(Vec3::new(4.0, 6.0, 20.0), crate::light::Attenuation::NONE, None, colours).unwrap());
            render(&scene, &cam, &RenderSettings { width: 64, height: 16, ids: true, threads: Some(1), ..Default::default() }, &AtomicBool::new(false)).unwrap()
        };
        let (mut near_over_far, mut checked) = (0, 0);
        for _ in 0..300 {
            let (mut p, mut n) = (Vec::new(), Vec::new());
            for z in [-1.0, 1.0] {
                for _ in 0..3 {
                    p.push(Vec3::new(68.0 * next() - 34.0, 18.0 * next() - 9.0, z));
                    n.push(Vec3::new(next() - 0.5, next() - 0.5, 1.0).normalize());
                }
                // Wound to face the camera, so that the far one is drawn first
                // (a mesh's back faces are drawn after its front faces).
                let k = p.len() - 3;
                if (p[k + 1] - p[k]).cross(p[k + 2] - p[k]).z < 0.0 {
                    p.swap(k + 1, k + 2);
                    n.swap(k + 1, k + 2);
                }
            }
            let (both, far, near) = (draw(&p, &n), draw(&p[..3], &n[..3]), draw(&p[3..], &n[3..]));
            let (ids, far_ids) = (both.ids.as_ref().unwrap(), far.ids.as_ref().unwrap());
            for i in 0..ids.len() {
                let alone = match ids[i] {
                    0 => &far,
                    1 => &near,
                    _ => continue,
                };
                assert_eq!(both.rgb[3 * i..3 * i + 3], alone.rgb[3 * i..3 * i + 3], "pixel {i}, triangle {}", ids[i]);
                checked += 1;
                near_over_far += (ids[i] == 1 && far_ids[i] == 0) as usize;
            }
        }
        // The near triangle drew over the far one at many pixels.
        assert!(near_over_far > 2000 && checked > near_over_far, "{near_over_far} of {checked}");
    }

    #[test]
    fn a_meshs_front_faces_are_drawn_before_its_back_faces() {
        // A square card at z = 0 modelled twice, once each way round (the
        // layer facing -z along the other diagonal), at the same positions:
        // seen along the z axis, every fragment of one layer ties exactly
        // with the other's. Front faces are drawn first, so the layer facing
        // the eye wins every tie (tolerance 0: every covered pixel), whichever
        // layer comes first in the mesh, from either side, at any thread
        // count, with the coarse depth and without it (error bounds on). The
        // card 2 across lies inside every clip plane; 2e5 across, the guard
        // band clips it, and it faces as its clipped polygon does.
        for half in [1.0f32, 1e5] {
            let corners = [Vec3::new(-half, -half, 0.0), Vec3::new(half, -half, 0.0), Vec3::new(half, half, 0.0), Vec3::new(-half, half, 0.0)];
            let (plus, minus) = ([[0, 1, 2], [0, 2, 3]], [[4, 7, 5], [5, 7, 6]]);
            for back_first in [false, true] {
                let faces = if back_first { [minus, plus].concat() } else { [plus, minus].concat() };
                let mesh = Mesh::new([corners, corners].concat(), faces.clone(), None, None).unwrap();
                let ids_of = |layer: [[u32; 3]; 2]| -> Vec<i64> { (0..4).filter(|&t| layer.contains(&faces[t])).map(|t| t as i64).collect() };
                for (z, facing_eye) in [(3.0, ids_of(plus)), (-3.0, ids_of(minus))] {
                    let cam = camera(DVec3::new(0.0, 0.0, z), DVec3::ZERO, 50.0, 0.5);
                    for threads in [1, 2, 3] {
                        for error_bounds in [false, true] {
                            let s = RenderSettings { ids: true, threads: Some(threads), error_bounds, ..settings(64, 48) };
                            let f = render(&scene_of(mesh.clone()), &cam, &s, &AtomicBool::new(false)).unwrap();
                            let what = format!("card {half}, back first {back_first}, eye at z = {z}, {threads} threads, error bounds {error_bounds}");
                            assert!(!f.report[0].hidden_back_faces_culled, "{what}: the card is open");
                            let ids = f.ids.unwrap();
                            let covered = ids.iter().filter(|&&i| i >= 0).count();
                            assert!(covered > 800, "{what}: {covered} pixels covered");
                            let lost = ids.iter().filter(|&&i| i >= 0 && !facing_eye.contains(&i)).count();
                            assert_eq!(lost, 0, "{what}: {lost} of {covered} pixels show the layer facing away");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn culling_the_hidden_back_faces_of_a_closed_mesh_changes_no_pixel() {
        // The same torus, alone (closed: its back faces are culled) and with one
        // more triangle behind the camera (open: they are drawn and depth-tested).
        let torus = crate::shapes::torus(1.0, 0.4, 40, 20).unwrap();
        let mut p = torus.positions.clone();
        let n = p.len() as u32;
        p.extend([Vec3::new(0.0, 0.0, 9.0), Vec3::new(1.0, 0.0, 9.0), Vec3::new(0.0, 1.0, 9.0)]);
        let mut t = torus.indices.clone();
        t.push([n, n + 1, n + 2]);
        let mut normals = torus.normals.clone();
        normals.extend([Vec3::Z; 3]);
        let open = Mesh::new(p, t, Some(normals), None).unwrap();
        let colours = LightColours { ambient: Vec3::ZERO, diffuse: Vec3::ONE, specular: Vec3::ONE };
        let cam = camera(DVec3::new(0.5, 2.0, 3.0), DVec3::ZERO, 45.0, 0.1);
        for shading in [ShadingMode::Flat, ShadingMode::Gouraud, ShadingMode::Phong] {
            let frame = |mesh: &Mesh| {
                let mut scene = scene_of(mesh.clone());
                scene.items[0].material = None;
                scene.lights.push(Light::point(Vec3::new(2.0, 3.0, 4.0), crate::light::Attenuation::NONE, None, colours).unwrap());
                let s = RenderSettings { width: 160, height: 120, shading, depth: true, ..Default::default() };
                render(&scene, &cam, &s, &AtomicBool::new(false)).unwrap()
            };
            let (culled, drawn) = (frame(&torus), frame(&open));
            assert!(culled.report[0].hidden_back_faces_culled && !drawn.report[0].hidden_back_faces_culled);
            assert!(culled.report[0].drawn.iter().sum::<u64>() < drawn.report[0].drawn.iter().sum::<u64>());
            // Tolerance 0: every back face lies behind a front face, so no pixel changes
            // (a depth tie at a silhouette could; this view has none).
            let differ = culled.rgb.chunks(3).zip(drawn.rgb.chunks(3)).enumerate().filter(|(_, (a, b))| a != b).map(|(i, (a, b))| (i % 160, i / 160, a.to_vec(), b.to_vec())).collect::<Vec<_>>();
            assert!(differ.is_empty(), "{shading:?}: {} pixels differ, first {:?}", differ.len(), &differ[..differ.len().min(4)]);
            assert!(culled.depth == drawn.depth, "{shading:?}: depth differs");
        }
        // From inside the torus's bounding sphere nothing is culled.
        let inside = camera(DVec3::new(0.0, 0.2, 0.0), DVec3::new(1.0, 0.0, 0.0), 60.0, 0.05);
        let s = RenderSettings { width: 32, height: 32, ..Default::default() };
        assert!(!render(&scene_of(torus), &inside, &s, &AtomicBool::new(false)).unwrap().report[0].hidden_back_faces_culled);
    }

    /// How many set-up triangles cover each pixel centre, through the real
    /// vertex stage, clipping and setup (shading aside).
    fn coverage_counts(mesh: &Mesh, cam: &Camera, w: u32, h: u32, cull: bool) -> Vec<u8> {
        let settings = RenderSettings { width: w, height: h, cull_back_faces: cull, shading: ShadingMode::Flat, ..Default::default() };
        let planes = ClipPlanes::new(w, h);
        let verts = vertex::transform(&mesh.positions, &cam.view(), &cam.projection_matrix(w as f64 / h as f64), &planes, w, h, Isa::detect());
        let lights = Lights::default();
        let materials = [Material::default()];
        let ctx = ShadeContext { materials: &materials, lights: &lights, model: SpecularModel::Blinn, viewer: Viewer::Infinite(Vec3::Z), two_sided: false };
        let posed = pose(mesh, &Transform::IDENTITY).unwrap();
        let asm = Assembly { mesh, posed: &posed, verts: &verts, ctx: &ctx, mode: ShadingMode::Flat, planes, settings: &settings, overridden: true, first_id: 0, cull, occlusion: false, large: false };
        let mut work = ChunkWork::new(0, (h as usize).div_ceil(BAND_ROWS));
        for f in 0..mesh.indices.len() {
            asm.triangle(f, &mut work);
        }
        let mut count = vec![0u8; (w * h) as usize];
        for t in &work.tris {
            let c = &t.setup.coverage;
            for y in c.first_row..=c.last_row {
                let (x0, x1) = c.span(y);
                for x in x0..x1 {
                    count[(y as u32 * w + x as u32) as usize] += 1;
                }
            }
        }
        count
    }

    #[test]
    fn closed_meshes_are_watertight() {
        // Along any ray, a closed surface is entered as often as it is left: so
        // with the fill rule right, the front faces cover each pixel exactly half
        // as often as all faces, with no cracks (0 front, 2 all) or double hits.
        let cases = [
            (crate::shapes::uv_sphere(1.0, 40, 20).unwrap(), DVec3::new(0.3, 0.2, 3.0)),
            (crate::shapes::torus(1.0, 0.4, 48, 24).unwrap(), DVec3::new(0.0, 2.5, 2.0)),
            (crate::shapes::cube(1.5).unwrap(), DVec3::new(2.0, 1.5, 2.5)),
        ];
        for (k, (mesh, eye)) in cases.iter().enumerate() {
            let cam = camera(*eye, DVec3::ZERO, 50.0, 0.1);
            let (w, h) = (120, 90);
            let all = coverage_counts(mesh, &cam, w, h, false);
            let front = coverage_counts(mesh, &cam, w, h, true);
            let covered = front.iter().filter(|&&c| c > 0).count();
            assert!(covered > 500, "case {k}: only {covered} pixels covered");
            for i in 0..all.len() {
                assert_eq!(all[i], 2 * front[i], "case {k}: pixel ({}, {}) covered {} times by all faces, {} by front faces", i as u32 % w, i as u32 / w, all[i], front[i]);
            }
        }
    }

    #[test]
    fn triangles_the_coarse_depth_drops_would_have_drawn_nothing() {
        // A wall of small triangles drawn first; then, shuffled, a soup of
        // triangles in front of it, behind it and through it, and copies of
        // the wall's triangles moved nearer or farther by 1 to 64 float32
        // ulps of their NDC depth (about 2e-6 in world z each): where the
        // walker's rounding, and `nearest_depth`'s bound on it, decide.
        // With the coarse depth (error bounds off) and without it (on), the
        // image, ids, depth and counts must be the same, bit for bit
        // (tolerance 0), and many triangles must have been dropped.
        let mut rng = crate::test_rng::XorShift(0x2545f4914f6cdd1d);
        let (mut p, mut t) = (Vec::new(), Vec::new());
        let tri = |p: &mut Vec<Vec3>, t: &mut Vec<[u32; 3]>, v: [Vec3; 3]| {
            let n = p.len() as u32;
            p.extend(v);
            t.push([n, n + 1, n + 2]);
        };
        let cells = 24;
        let corner = |i: usize, j: usize| Vec3::new(-1.4 + 1.8 * i as f32 / cells as f32, -1.0 + 2.0 * j as f32 / cells as f32, 0.3);
        let mut wall = Vec::new();
        for i in 0..cells {
            for j in 0..cells {
                let (a, b, c, d) = (corner(i, j), corner(i + 1, j), corner(i + 1, j + 1), corner(i, j + 1));
                wall.extend([[a, b, c], [a, c, d]]);
            }
        }
        wall.iter().for_each(|&w| tri(&mut p, &mut t, w));
        let mut rest = Vec::new();
        // Enough that each region of three threads' sets up several chunks (the coarse depth is updated between them).
        for _ in 0..12000 {
            let c = Vec3::new(2.6 * rng.unit_f32() - 1.3, 2.2 * rng.unit_f32() - 1.1, 1.5 * rng.unit_f32() - 0.9);
            let mut offset = || Vec3::new(rng.unit_f32() - 0.5, rng.unit_f32() - 0.5, 0.2 * (rng.unit_f32() - 0.5)) * 0.3;
            rest.push(([c + offset(), c + offset(), c + offset()], false));
        }
        for w in &wall {
            let ulps = (rng.next_u64() % 64 + 1) as f32 * if rng.next_u64() % 2 == 0 { 1.0 } else { -1.0 };
            // Nearer (towards the eye at z = 3) where `ulps` is positive.
            rest.push((w.map(|v| v + Vec3::Z * (2e-6 * ulps)), ulps > 0.0));
        }
        for k in (1..rest.len()).rev() {
            rest.swap(k, (rng.next_u64() % (k as u64 + 1)) as usize);
        }
        rest.iter().for_each(|&(r, _)| tri(&mut p, &mut t, r));
        let nearer: Vec<bool> = std::iter::repeat_n(false, wall.len()).chain(rest.iter().map(|r| r.1)).collect();
        let mut scene = scene_of(Mesh::new(p, t, None, None).unwrap());
        scene.items[0].material = None;
        let colours = LightColours { ambient: Vec3::splat(0.1), diffuse: Vec3::ONE, specular: Vec3::ONE };
        scene.lights.push(Light::point(Vec3::new(1.0, 2.0, 4.0), crate::light::Attenuation::NONE, None, colours).unwrap());
        let cam = camera(DVec3::new(0.2, 0.1, 3.0), DVec3::ZERO, 50.0, 0.1);
        let bits = |v: &Option<Vec<f32>>| v.as_ref().unwrap().iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for shading in [ShadingMode::Flat, ShadingMode::Gouraud, ShadingMode::Phong] {
            for threads in [1, 2, 3] {
                let frame = |error_bounds| {
                    let s = RenderSettings { width: 211, height: 157, shading, linear: true, depth: true, ids: true, error_bounds, threads: Some(threads), ..Default::default() };
                    render(&scene, &cam, &s, &AtomicBool::new(false)).unwrap()
                };
                let (dropping, all) = (frame(false), frame(true));
                let what = format!("{shading:?}, {threads} threads");
                assert!(dropping.report[0].occluded > 1000 && all.report[0].occluded == 0, "{what}: {} dropped", dropping.report[0].occluded);
                assert_eq!(dropping.report[0].drawn, all.report[0].drawn, "{what}");
                assert_eq!(dropping.rgb, all.rgb, "{what}");
                assert_eq!(dropping.ids, all.ids, "{what}");
                assert_eq!(bits(&dropping.linear), bits(&all.linear), "{what}");
                assert_eq!(bits(&dropping.depth), bits(&all.depth), "{what}");
                // The copies a few ulps nearer win pixels, and thousands of triangles
                // are dropped at each thread count: the test is at the edge.
                let won = dropping.ids.as_ref().unwrap().iter().filter(|&&i| i >= 0 && nearer[i as usize]).count();
                assert!(won > 200, "{what}: the nearer copies drew {won} pixels");
            }
        }
    }

    #[test]
    fn inside_a_closed_mesh_every_pixel_is_covered_once() {
        // From just inside a sphere every ray leaves it exactly once; the faces
        // around the eye cross the near plane, so their clipped pieces must tile too.
        let mesh = crate::shapes::uv_sphere(1.0, 40, 20).unwrap();
        for target in [DVec3::ZERO, DVec3::new(0.7, 0.3, 0.0)] {
            let cam = camera(DVec3::new(0.0, 0.0, 0.95), target, 100.0, 0.02);
            let all = coverage_counts(&mesh, &cam, 80, 60, false);
            assert!(all.iter().all(|&c| c == 1), "counts seen: {:?}", (0..=3).map(|v| all.iter().filter(|&&c| c == v).count()).collect::<Vec<_>>());
            // All of them are back faces seen from inside.
            assert!(coverage_counts(&mesh, &cam, 80, 60, true).iter().all(|&c| c == 0));
        }
    }

    #[test]
    fn sizes_and_cancel_are_checked() {
        assert!(check_size(0, 10).is_err());
        assert!(check_size(100_000, 100_000).is_err());
        assert!(check_size(1920, 1080).is_ok());
        let scene = scene_of(crate::shapes::cube(1.0).unwrap());
        let cam = camera(DVec3::new(0.0, 0.0, 3.0), DVec3::ZERO, 45.0, 0.1);
        assert_eq!(render(&scene, &cam, &settings(8, 8), &AtomicBool::new(true)).unwrap_err(), Error::Cancelled);
    }
}

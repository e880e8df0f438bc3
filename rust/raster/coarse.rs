//! The coarse depth buffer: per tile of a band (its rows by `TILE`
//! columns) a depth no nearer than the farthest its pixels hold, so that
//! setup can drop a triangle lying wholly behind what is already drawn
//! before its shading inputs are computed or its spans walked: the
//! hierarchical z of GPUs, one level deep. A tile's bound only ever errs
//! far (it starts at +inf, and the depth buffer only comes nearer between
//! updates), so a triangle it drops would have failed the `less` test
//! (`scan::step`) at every pixel, and the image is the same bit for bit.

use crate::raster::scan::Band;
use std::ops::RangeInclusive;

/// Tile width in pixels: one 256-bit vector of depths a row. Small, so
/// that a small triangle's tiles are soon covered whole, and an update
/// re-reads little beyond the pixels written.
pub const TILE: usize = 8;

/// The most rows a band may have: a tile's rows touched are one `u16`.
pub const MAX_ROWS: usize = 16;

/// What the depth buffer is cleared to (`Band::clear`).
const CLEARED: f32 = 1.0;

/// The larger of two depths: a comparison, not `f32::max`, so that it
/// compiles to `maxps` (the buffer holds no NaN: a NaN depth never passes the test).
#[inline(always)]
fn more(m: f32, z: f32) -> f32 {
    if z > m { z } else { m }
}

/// The farthest of `N` depths (`N` a power of two), halves against halves:
/// vector maxima, where a fold is a chain of `N - 1` scalar ones.
#[inline(always)]
fn farthest<const N: usize>(z: &[f32; N]) -> f32 {
    let mut m = *z;
    let mut n = N;
    while n > 1 {
        n /= 2;
        for k in 0..n {
            m[k] = more(m[k], m[k + n]);
        }
    }
    m[0]
}

/// The coarse depth of a run of bands (a region's); empty (`default`) until made.
#[derive(Debug, Default)]
pub struct CoarseDepth {
    tiles_per_band: usize,
    /// Per band, per tile: a depth at or beyond every pixel's in the depth buffer.
    far: Vec<f32>,
    /// Per tile, per row: a depth at or beyond each of the row's pixels.
    /// An update re-reads only the rows written since the last: re-reading
    /// all of a tile's rows, most of them last touched long before and gone
    /// from the cache, was most of the update's cost (docs/profile.md,
    /// nineteenth round). Every row starts at the cleared depth buffer's 1,
    /// which no depth it holds exceeds (a fragment passes only where it is
    /// nearer than what the buffer holds); rows past a band's last (the
    /// frame's last band may be shorter) at -inf, which bounds nothing, so
    /// that a tile's bound is the farthest of all `MAX_ROWS`.
    row_far: Vec<f32>,
    /// Per tile, the rows a triangle set up since the last update may
    /// write (bit r: row r of its band); and those tiles, in the order first marked.
    dirty: Vec<u16>,
    written: Vec<u32>,
}

impl CoarseDepth {
    /// Nothing known yet of bands of `rows` rows each, `width` pixels wide:
    /// every tile +inf, which hides nothing.
    pub fn new(rows: impl ExactSizeIterator<Item = usize>, width: usize) -> CoarseDepth {
        let tiles_per_band = width.div_ceil(TILE);
        let tiles = rows.len() * tiles_per_band;
        // A fill, then the rows past a short band's last: built a value at a
        // time, the bounds took 4.5% of the instructions of a frame that
        // has no use for them (the 306,176-triangle sphere's, in Gouraud).
        let mut row_far = vec![CLEARED; tiles * MAX_ROWS];
        for (band, n) in rows.enumerate() {
            debug_assert!(n <= MAX_ROWS, "a band of {n} rows");
            if n < MAX_ROWS {
                for tile in row_far[band * tiles_per_band * MAX_ROWS..][..tiles_per_band * MAX_ROWS].chunks_exact_mut(MAX_ROWS) {
                    tile[n..].fill(f32::NEG_INFINITY);
                }
            }
        }
        CoarseDepth { tiles_per_band, far: vec![f32::INFINITY; tiles], row_far, dirty: vec![0; tiles], written: Vec::new() }
    }

    /// Not made yet (`default`).
    pub fn is_empty(&self) -> bool {
        self.far.is_empty()
    }

    /// Note that a triangle set up for band `band` may write its columns
    /// `first..=last` in rows `top..=bottom` of that band (from its first).
    #[inline(always)]
    pub fn touch(&mut self, band: usize, first: usize, last: usize, top: usize, bottom: usize) {
        debug_assert!(top <= bottom && bottom < MAX_ROWS);
        let rows = ((2u32 << bottom) - (1u32 << top)) as u16;
        let row = band * self.tiles_per_band;
        for t in row + first / TILE..=row + last / TILE {
            if self.dirty[t] == 0 {
                self.written.push(t as u32);
            }
            self.dirty[t] |= rows;
        }
    }

    /// Bring the tiles written since the last update up to date from the
    /// depth buffers of `bands` (the run this covers), after their walks.
    #[inline(always)]
    pub fn update(&mut self, bands: &[Band]) {
        for &t in &self.written {
            let t = t as usize;
            let (band, tile) = (&bands[t / self.tiles_per_band], t % self.tiles_per_band);
            let (c0, width) = (tile * TILE, band.width);
            let row_far: &mut [f32; MAX_ROWS] = (&mut self.row_far[t * MAX_ROWS..][..MAX_ROWS]).try_into().expect("a tile's rows");
            // A loop over the set bits, not a filtered range (left out of line).
            let mut rows = self.dirty[t] as u32;
            while rows != 0 {
                let r = rows.trailing_zeros() as usize;
                rows &= rows - 1;
                let z = &band.zbuf[r * width + c0..r * width + width.min(c0 + TILE)];
                row_far[r] = match <&[f32; TILE]>::try_from(z) {
                    Ok(z) => farthest(z),
                    // The last tile of a row whose width is not a whole number of tiles.
                    Err(_) => z.iter().fold(f32::NEG_INFINITY, |m, &z| more(m, z)),
                };
            }
            self.far[t] = farthest(row_far);
            self.dirty[t] = 0;
        }
        self.written.clear();
    }

    /// `update` compiled for AVX2: a tile's row of eight depths in one
    /// vector, where the baseline takes two. Compiled for the baseline, the
    /// update was 6% of the bunny's Gouraud frame (docs/profile.md,
    /// eighteenth round).
    ///
    /// # Safety
    /// The CPU must have AVX2 (`isa::Isa::Avx2`, detected at run time).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    pub fn update_avx2(&mut self, bands: &[Band]) {
        self.update(bands)
    }

    /// Whether a surface whose depth is at least `nearest` everywhere over
    /// columns `first..=last` of bands `bands` would fail the depth test at
    /// every pixel there: every tile it meets holds nothing farther.
    /// Loops of their own: `RangeInclusive`'s iterator was left out of line.
    #[inline(always)]
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // `!(a <= b)` is true for a NaN, as meant
    pub fn hides(&self, bands: RangeInclusive<usize>, first: usize, last: usize, nearest: f32) -> bool {
        let (t0, t1) = (first / TILE, last / TILE);
        let mut b = *bands.start();
        while b <= *bands.end() {
            let far = &self.far[b * self.tiles_per_band..][..=t1];
            let mut t = t0;
            while t <= t1 {
                // Written so that a NaN `nearest` hides nothing.
                if !(far[t] <= nearest) {
                    return false;
                }
                t += 1;
            }
            b += 1;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn band<'a>(y0: usize, rows: usize, width: usize, rgb: &'a mut [u8], zbuf: &'a mut [f32]) -> Band<'a> {
        Band { y0, rows, width, rgb, zbuf, linear: None, depth: None, ids: None, bary: None, colour: None }
    }

    #[test]
    fn tiles_hold_the_farthest_depth_of_what_was_written() {
        // Two bands of 3 rows, 20 columns: tiles 0..8, 8..16 and 16..20.
        let (width, rows) = (20, 3);
        let mut rgb = vec![0u8; 6 * width * rows];
        let mut zbuf = vec![1.0f32; 2 * width * rows];
        let mut coarse = CoarseDepth::new([rows; 2].into_iter(), width);
        assert!(!coarse.hides(0..=1, 0, width - 1, 0.99), "nothing known: nothing hidden");
        // Band 0: columns 8..20 drawn at 0.5, one pixel of tile 1 at 0.7.
        for r in 0..rows {
            zbuf[r * width + 8..(r + 1) * width].fill(0.5);
        }
        zbuf[2 * width + 11] = 0.7;
        coarse.touch(0, 8, 19, 0, 2);
        let update = |coarse: &mut CoarseDepth, rgb: &mut [u8], zbuf: &mut [f32]| {
            let (r0, r1) = rgb.split_at_mut(3 * width * rows);
            let (z0, z1) = zbuf.split_at_mut(width * rows);
            coarse.update(&[band(0, rows, width, r0, z0), band(rows, rows, width, r1, z1)]);
        };
        update(&mut coarse, &mut rgb, &mut zbuf);
        // Tile 0 was not written: still unknown, so it hides nothing.
        assert!(!coarse.hides(0..=0, 0, 7, 2.0));
        assert!(coarse.hides(0..=0, 8, 15, 0.7), "tile 1's farthest is 0.7");
        assert!(!coarse.hides(0..=0, 8, 15, 0.69));
        assert!(coarse.hides(0..=0, 16, 19, 0.5), "the last tile, 4 columns wide");
        assert!(!coarse.hides(0..=0, 16, 19, 0.49));
        assert!(!coarse.hides(0..=0, 0, 19, 0.9), "a triangle over tile 0 too");
        // Band 1 was never updated: no triangle reaching it is hidden.
        assert!(!coarse.hides(0..=1, 16, 19, 0.9));
        // An update with nothing touched since changes nothing; one with a tile touched updates it.
        zbuf[..width * rows].fill(0.25);
        update(&mut coarse, &mut rgb, &mut zbuf);
        assert!(!coarse.hides(0..=0, 8, 15, 0.6));
        // Only the rows marked are read again: the others keep their older, farther bound.
        coarse.touch(0, 10, 12, 1, 1);
        update(&mut coarse, &mut rgb, &mut zbuf);
        assert!(coarse.hides(0..=0, 8, 15, 0.7) && !coarse.hides(0..=0, 8, 15, 0.69), "rows 0 and 2 still bound by 0.5 and 0.7");
        coarse.touch(0, 10, 12, 0, 0);
        coarse.touch(0, 10, 12, 2, 2);
        update(&mut coarse, &mut rgb, &mut zbuf);
        assert!(coarse.hides(0..=0, 8, 15, 0.25) && !coarse.hides(0..=0, 16, 19, 0.3));
        // A tile first written in one row: its other rows are not read (here
        // written behind the coarse depth's back), but bound by the cleared 1.
        let band1 = width * rows;
        zbuf[band1..].fill(0.5);
        zbuf[band1..band1 + 8].fill(0.125);
        coarse.touch(1, 0, 7, 0, 0);
        update(&mut coarse, &mut rgb, &mut zbuf);
        assert!(coarse.hides(1..=1, 0, 7, 1.0) && !coarse.hides(1..=1, 0, 7, 0.99), "rows 1 and 2 of band 1 unread: bound by 1");
    }
}

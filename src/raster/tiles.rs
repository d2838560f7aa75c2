//! Screen tiles: takes an image size, produces tile-major buffers whose tiles are handed out as
//! disjoint `&mut` regions to ONE `par_iter_mut` (the only parallel loop over pixels in the
//! crate). The sequential path iterates the same tiles in order and is the gold reference:
//! every tile computes the same values whichever thread runs it, so output is bit-identical.

use rayon::prelude::*;

/// Tile side in pixels. Measured (whole `render`, 512×512, 2-core Xeon VM, 9 interleaved runs,
/// median): default scene 115 / 117 / 120 ms, 69k-triangle bunny 116 / 121 / 130 ms, sphere
/// grid 221 / 224 / 233 ms for tiles of 16 / 32 / 64 px. Small tiles cull quads and wedges more
/// finely against each tile's receiver bounds and balance rayon's work stealing better; the cost
/// (more bin entries for large primitives) is small. A tile's G-buffer (8 B/px) and V-buffer
/// stay in L1.
pub const TILE: usize = 16;
pub const TILE_PIXELS: usize = TILE * TILE;

/// A tile's position and its pixel rectangle `[x0, x1) × [y0, y1)` clipped to the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TileCoord {
    pub index: usize,
    pub tx: u32,
    pub ty: u32,
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl TileCoord {
    /// Index of pixel (x, y) (image coordinates) inside this tile's slice.
    #[inline]
    pub fn local(&self, x: u32, y: u32) -> usize {
        debug_assert!(x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1);
        (y - self.y0) as usize * TILE + (x - self.x0) as usize
    }
}

/// Inclusive-exclusive pixel rectangle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PixelRect {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl PixelRect {
    pub fn is_empty(&self) -> bool {
        self.x0 >= self.x1 || self.y0 >= self.y1
    }
    pub fn intersect(&self, o: &PixelRect) -> PixelRect {
        PixelRect { x0: self.x0.max(o.x0), y0: self.y0.max(o.y0), x1: self.x1.min(o.x1), y1: self.y1.min(o.y1) }
    }
    pub fn area(&self) -> u64 {
        if self.is_empty() { 0 } else { (self.x1 - self.x0) as u64 * (self.y1 - self.y0) as u64 }
    }
    /// Conservative pixel rectangle of a continuous screen-space box (pixel centres at +0.5),
    /// clamped to a `width × height` image. `None` if it misses the image.
    pub fn from_screen_bounds(min_x: f64, min_y: f64, max_x: f64, max_y: f64, width: u32, height: u32) -> Option<PixelRect> {
        if !(min_x <= max_x && min_y <= max_y) {
            return None;
        }
        // Pixel x is covered only if its centre x + 0.5 lies in [min_x, max_x]; widen by 1e-3
        // pixel, far above the rounding of the f64 projection and of the f32 edge functions
        // (~1e-7 relative, i.e. ~1e-4 px at 1000 px), so rounding can never lose a pixel.
        const MARGIN: f64 = 1e-3;
        let lo = |v: f64, n: u32| (v - 0.5 - MARGIN).ceil().clamp(0.0, n as f64) as u32;
        let hi = |v: f64, n: u32| ((v - 0.5 + MARGIN).floor() + 1.0).clamp(0.0, n as f64) as u32;
        let r = PixelRect { x0: lo(min_x, width), y0: lo(min_y, height), x1: hi(max_x, width), y1: hi(max_y, height) };
        (!r.is_empty()).then_some(r)
    }
}

/// Pixels of the tile-padded buffers of a `width × height` image (what one full-screen buffer
/// holds).
pub fn padded_pixels(width: u32, height: u32) -> u64 {
    (TileGrid::new(width, height).tile_count() * TILE_PIXELS) as u64
}

/// Tile grid of an image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TileGrid {
    pub width: u32,
    pub height: u32,
    pub tiles_x: u32,
    pub tiles_y: u32,
}

impl TileGrid {
    pub fn new(width: u32, height: u32) -> TileGrid {
        TileGrid { width, height, tiles_x: width.div_ceil(TILE as u32), tiles_y: height.div_ceil(TILE as u32) }
    }
    pub fn tile_count(&self) -> usize {
        (self.tiles_x * self.tiles_y) as usize
    }
    pub fn coord(&self, index: usize) -> TileCoord {
        let tx = index as u32 % self.tiles_x;
        let ty = index as u32 / self.tiles_x;
        let x0 = tx * TILE as u32;
        let y0 = ty * TILE as u32;
        TileCoord { index, tx, ty, x0, y0, x1: (x0 + TILE as u32).min(self.width), y1: (y0 + TILE as u32).min(self.height) }
    }
    pub fn rect(&self, index: usize) -> PixelRect {
        let c = self.coord(index);
        PixelRect { x0: c.x0, y0: c.y0, x1: c.x1, y1: c.y1 }
    }
    /// The rows of tiles `r` overlaps: (index of the row's first tile, first and end column).
    pub fn tile_rows_overlapping(&self, r: &PixelRect) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
        let tx0 = r.x0 / TILE as u32;
        let ty0 = r.y0 / TILE as u32;
        let tx1 = if r.is_empty() { tx0 } else { (r.x1 - 1) / TILE as u32 + 1 };
        let ty1 = if r.is_empty() { ty0 } else { (r.y1 - 1) / TILE as u32 + 1 };
        (ty0..ty1).map(move |ty| ((ty * self.tiles_x) as usize, tx0 as usize, tx1 as usize))
    }
    /// Tile indices overlapped by a pixel rectangle, in row-major tile order.
    pub fn tiles_overlapping(&self, r: &PixelRect) -> impl Iterator<Item = usize> + '_ {
        self.tile_rows_overlapping(r).flat_map(|(row, tx0, tx1)| row + tx0..row + tx1)
    }
}

/// A tile-major image buffer: tile `i` owns `data[i*TILE_PIXELS .. (i+1)*TILE_PIXELS]`
/// (pixels outside the image in edge tiles are padding).
#[derive(Clone, Debug)]
pub struct TiledBuffer<T> {
    pub grid: TileGrid,
    pub data: Vec<T>,
}

impl<T: Clone + Send + Sync> TiledBuffer<T> {
    pub fn new(width: u32, height: u32, fill: T) -> Self {
        let grid = TileGrid::new(width, height);
        TiledBuffer { grid, data: vec![fill; grid.tile_count() * TILE_PIXELS] }
    }
    #[inline]
    pub fn index(&self, x: u32, y: u32) -> usize {
        let t = (y / TILE as u32 * self.grid.tiles_x + x / TILE as u32) as usize;
        t * TILE_PIXELS + (y as usize % TILE) * TILE + x as usize % TILE
    }
    #[inline]
    pub fn get(&self, x: u32, y: u32) -> &T {
        &self.data[self.index(x, y)]
    }
    pub fn tile(&self, index: usize) -> &[T] {
        &self.data[index * TILE_PIXELS..(index + 1) * TILE_PIXELS]
    }
    /// Row-major copy of the image (padding dropped).
    pub fn to_row_major(&self) -> Vec<T> {
        let (w, h) = (self.grid.width, self.grid.height);
        let mut out = Vec::with_capacity((w * h) as usize);
        for y in 0..h {
            // Each image row is a run of tile rows: copy them whole.
            let (ty, ry) = (y as usize / TILE, y as usize % TILE);
            for tx in 0..self.grid.tiles_x as usize {
                let t = ty * self.grid.tiles_x as usize + tx;
                let n = (w as usize - tx * TILE).min(TILE);
                let start = t * TILE_PIXELS + ry * TILE;
                out.extend_from_slice(&self.data[start..start + n]);
            }
        }
        out
    }
    /// Runs `f` on every tile with exclusive access to its pixels: in parallel (rayon) or, when
    /// `sequential`, in tile order on the calling thread. The two give identical results.
    pub fn for_each_tile<F>(&mut self, sequential: bool, f: F)
    where
        F: Fn(TileCoord, &mut [T]) + Sync + Send,
    {
        let grid = self.grid;
        if sequential {
            self.data.chunks_mut(TILE_PIXELS).enumerate().for_each(|(i, t)| f(grid.coord(i), t));
        } else {
            self.data.par_chunks_mut(TILE_PIXELS).enumerate().for_each(|(i, t)| f(grid.coord(i), t));
        }
    }
}

/// Per-tile lists of primitive indices, each list in submission order (so every tile processes
/// its primitives in the same order as the sequential reference).
#[derive(Clone, Debug)]
pub struct Bins {
    pub lists: Vec<Vec<u32>>,
}

impl Bins {
    /// Bins primitive `i` into every tile its rectangle `rects[i]` overlaps.
    pub fn build(grid: &TileGrid, rects: &[Option<PixelRect>]) -> Bins {
        let mut lists = vec![Vec::new(); grid.tile_count()];
        for (i, r) in rects.iter().enumerate() {
            if let Some(r) = r {
                for t in grid.tiles_overlapping(r) {
                    lists[t].push(i as u32);
                }
            }
        }
        Bins { lists }
    }
    /// Like [`Bins::build`], keeping a (primitive, tile) pair only where `accept` says the
    /// primitive may touch the tile (conservative tile-level culling).
    pub fn build_with(grid: &TileGrid, rects: &[Option<PixelRect>], accept: impl Fn(usize, usize) -> bool + Sync) -> Bins {
        use rayon::prelude::*;
        let per_prim: Vec<Vec<u32>> = rects
            .par_iter()
            .enumerate()
            .map(|(i, r)| match r {
                Some(r) => grid.tiles_overlapping(r).filter(|&t| accept(i, t)).map(|t| t as u32).collect(),
                None => Vec::new(),
            })
            .collect();
        let mut lists = vec![Vec::new(); grid.tile_count()];
        for (i, tiles) in per_prim.iter().enumerate() {
            for &t in tiles {
                lists[t as usize].push(i as u32);
            }
        }
        Bins { lists }
    }
    pub fn entries(&self) -> usize {
        self.lists.iter().map(|l| l.len()).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn row_major_round_trip_and_tiles_cover_image_once() {
        let mut b = TiledBuffer::new(70, 45, 0u32);
        b.for_each_tile(false, |c, t| {
            for y in c.y0..c.y1 {
                for x in c.x0..c.x1 {
                    t[c.local(x, y)] += y * 1000 + x + 1;
                }
            }
        });
        let rm = b.to_row_major();
        for y in 0..45 {
            for x in 0..70 {
                assert_eq!(rm[(y * 70 + x) as usize], y * 1000 + x + 1);
            }
        }
    }
    #[test]
    fn overlapping_tiles() {
        let g = TileGrid::new(100, 100);
        let t = TILE as u32;
        let r = PixelRect { x0: t - 1, y0: 0, x1: t + 1, y1: 1 };
        assert_eq!(g.tiles_overlapping(&r).collect::<Vec<_>>(), vec![0, 1]);
        let r = PixelRect { x0: 0, y0: t - 1, x1: 1, y1: t + 1 };
        assert_eq!(g.tiles_overlapping(&r).collect::<Vec<_>>(), vec![0, g.tiles_x as usize]);
    }
}

//! Row-major views of tiled buffers: takes a [`TiledBuffer`], produces its image rows as runs
//! of tile-row slices (each a contiguous `TILE`-wide piece of one tile), so a row-major copy or
//! a per-pixel combination of several same-grid buffers costs one sequential pass — instead of
//! a tile-index computation (with a division by the tile count) per pixel, as
//! [`TiledBuffer::get`] does.

use super::tiles::{TILE, TILE_PIXELS, TileGrid, TiledBuffer};

/// Calls `f(row_major_index, tiled_index, len)` for every tile-row segment of the image, in
/// row-major order: pixels `row_major_index..+len` of the image are `tiled_index..+len` of the
/// tiled buffer.
#[inline]
pub fn for_each_segment(grid: &TileGrid, mut f: impl FnMut(usize, usize, usize)) {
    let (w, h) = (grid.width as usize, grid.height as usize);
    for y in 0..h {
        let (ty, ly) = (y / TILE, y % TILE);
        for tx in 0..grid.tiles_x as usize {
            let x0 = tx * TILE;
            let tiled = (ty * grid.tiles_x as usize + tx) * TILE_PIXELS + ly * TILE;
            f(y * w + x0, tiled, TILE.min(w - x0));
        }
    }
}

/// Row-major image of `f` applied to every pixel (padding dropped); the same as
/// `buf.to_row_major().iter().map(f).collect()`.
pub fn map_row_major<T, U>(buf: &TiledBuffer<T>, mut f: impl FnMut(&T) -> U) -> Vec<U> {
    let mut out = Vec::with_capacity((buf.grid.width * buf.grid.height) as usize);
    for_each_segment(&buf.grid, |_, tiled, len| out.extend(buf.data[tiled..tiled + len].iter().map(&mut f)));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_are_the_row_major_order() {
        for (w, h) in [(70, 45), (16, 16), (1, 1), (33, 17)] {
            let mut b = TiledBuffer::new(w, h, 0u32);
            b.for_each_tile(true, |c, t| {
                for y in c.y0..c.y1 {
                    for x in c.x0..c.x1 {
                        t[c.local(x, y)] = y * 1000 + x + 1;
                    }
                }
            });
            assert_eq!(map_row_major(&b, |&v| v), b.to_row_major());
            let mut next = 0;
            for_each_segment(&b.grid, |rm, tiled, len| {
                assert_eq!(rm, next);
                next += len;
                assert_eq!(b.data[tiled], rm as u32 / w * 1000 + rm as u32 % w + 1);
            });
            assert_eq!(next, (w * h) as usize);
        }
    }
}

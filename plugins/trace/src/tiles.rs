//! Screen tiles, the unit of parallel work, and the primary pass over them.

use kinetrace_engine::simd::{Isa, SimdTask, dispatch};
use kinetrace_engine::{Hit, Intersector, RayPacket, RenderSettings, TraceMode, TraversalStats};
use rayon::prelude::*;

use crate::View;

/// A rectangle of pixels `[x0, x1) x [y0, y1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tile {
    /// First column.
    pub x0: u32,
    /// First row.
    pub y0: u32,
    /// One past the last column.
    pub x1: u32,
    /// One past the last row.
    pub y1: u32,
}

/// The tiles of edge `tile` covering a `width x height` image, row-major; the last row and
/// column of tiles are clipped to the image.
pub fn tiles(width: u32, height: u32, tile: u32) -> Vec<Tile> {
    let tile = tile.max(1);
    let mut out = Vec::new();
    for y0 in (0..height).step_by(tile as usize) {
        for x0 in (0..width).step_by(tile as usize) {
            out.push(Tile {
                x0,
                y0,
                x1: (x0 + tile).min(width),
                y1: (y0 + tile).min(height),
            });
        }
    }
    out
}

/// Traces one closest-hit ray per pixel into `out` (row-major, row 0 at the top), one band
/// of `settings.tile` rows per rayon task, and returns the summed counters. Inside a band the
/// rays go to the structure as packets of `settings.packet` x `settings.packet` pixels, or
/// one by one for [`TraceMode::Single`].
pub fn trace_primary(
    accel: &dyn Intersector,
    view: &View,
    settings: &RenderSettings,
    out: &mut [Option<Hit>],
) -> TraversalStats {
    let width = view.width as usize;
    assert_eq!(out.len(), view.pixels(), "one hit slot per pixel");
    let tile = settings.tile.max(1);
    let edge = settings.packet.clamp(1, 16);
    let single = settings.trace == TraceMode::Single;
    let (us, vs) = view.tables();
    out.par_chunks_mut(width * tile as usize)
        .enumerate()
        .map(|(band, rows)| {
            dispatch(PrimaryBand {
                accel,
                view,
                us: &us,
                vs: &vs,
                y0: band as u32 * tile,
                rows,
                edge,
                single,
            })
        })
        .reduce(TraversalStats::default, |mut a, b| {
            a.add(&b);
            a
        })
}

/// One band of rows of the primary pass, compiled for the dispatched SIMD level (the ray
/// making's square roots and divisions are most of the trace stage's own cost).
struct PrimaryBand<'a> {
    accel: &'a dyn Intersector,
    view: &'a View,
    us: &'a [f32],
    vs: &'a [f32],
    /// First row of the band.
    y0: u32,
    /// The band's hit slots, row-major.
    rows: &'a mut [Option<Hit>],
    edge: u32,
    single: bool,
}

impl SimdTask for PrimaryBand<'_> {
    type Out = TraversalStats;

    #[inline(always)]
    fn run<S: Isa>(self) -> TraversalStats {
        let Self {
            accel,
            view,
            us,
            vs,
            y0,
            rows,
            edge,
            single,
        } = self;
        let width = view.width as usize;
        let y1 = y0 + (rows.len() / width) as u32;
        let mut stats = TraversalStats::default();
        let mut packet = RayPacket::boxed();
        let mut rays = Vec::new();
        let mut hits = vec![None; (edge * edge) as usize];
        for py in (y0..y1).step_by(edge as usize) {
            let py1 = (py + edge).min(y1);
            for px in (0..view.width).step_by(edge as usize) {
                let px1 = (px + edge).min(view.width);
                packet.clear();
                for y in py..py1 {
                    view.push_row_packet(
                        &us[px as usize..px1 as usize],
                        vs[y as usize],
                        &mut packet,
                    );
                }
                // PERF: the tile's rows of the frame (24 bytes a pixel, in L3 at best) are
                // fetched while the packet is traced, so that the copy below does not wait
                // (measured in 5f11461).
                let w = (px1 - px) as usize;
                for y in py..py1 {
                    let at = (y - y0) as usize * width + px as usize;
                    kinetrace_engine::simd::prefetch_write(&rows[at..at + w]);
                }
                let hits = &mut hits[..packet.len()];
                if single {
                    packet.rays_into(&mut rays);
                    accel.intersect_each(&rays, hits, &mut stats);
                } else {
                    accel.intersect_packet(&packet, hits, &mut stats);
                }
                for (k, y) in (py..py1).enumerate() {
                    let row = &mut rows[(y - y0) as usize * width..][..width];
                    let (to, from) = (&mut row[px as usize..px1 as usize], &hits[k * w..][..w]);
                    // PERF: a whole row of the default 8-pixel edge as one fixed-size copy
                    // (vector moves, not a `memcpy` call per row; measured in e80cb7c).
                    if w == 8 {
                        let to: &mut [Option<Hit>; 8] = to.try_into().expect("8 pixels");
                        *to = from.try_into().expect("8 pixels");
                    } else {
                        to.copy_from_slice(from);
                    }
                }
            }
        }
        stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiles_cover_every_pixel_once() {
        let (w, h) = (37, 21);
        let mut seen = vec![0u8; (w * h) as usize];
        for t in tiles(w, h, 8) {
            for y in t.y0..t.y1 {
                for x in t.x0..t.x1 {
                    seen[(y * w + x) as usize] += 1;
                }
            }
        }
        assert!(seen.iter().all(|&n| n == 1));
    }
}

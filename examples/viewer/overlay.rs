//! Text drawn over the traced frame (fps, stage times, the keys), with the bundled DejaVu
//! Sans font rasterised by ab_glyph.

use ab_glyph::{Font, FontRef, PxScale, ScaleFont};

/// A font at a pixel size, drawing light text on a darkened band.
pub struct Overlay {
    font: FontRef<'static>,
    scale: PxScale,
}

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

impl Overlay {
    /// The overlay at `px` pixels per line.
    pub fn new(px: f32) -> Self {
        Self {
            font: FontRef::try_from_slice(FONT).expect("the bundled font parses"),
            scale: PxScale::from(px),
        }
    }

    /// Draws `lines` from the top-left corner of `buffer` (`width` pixels a row, 0RGB).
    pub fn draw(&self, buffer: &mut [u32], width: usize, lines: &[String]) {
        let font = self.font.as_scaled(self.scale);
        let line_height = (font.height() + font.line_gap()).ceil() as usize;
        let height = buffer.len() / width.max(1);
        let band = (lines.len() * line_height + 6).min(height);
        for px in &mut buffer[..band * width] {
            *px = (*px >> 1) & 0x7f7f7f;
        }
        for (row, line) in lines.iter().enumerate() {
            let baseline = 3.0 + row as f32 * line_height as f32 + font.ascent();
            let mut x = 6.0;
            for c in line.chars() {
                let id = font.glyph_id(c);
                let glyph = id.with_scale_and_position(self.scale, ab_glyph::point(x, baseline));
                x += font.h_advance(id);
                let Some(outline) = self.font.outline_glyph(glyph) else {
                    continue;
                };
                let b = outline.px_bounds();
                outline.draw(|gx, gy, coverage| {
                    let (px, py) = (b.min.x as i64 + gx as i64, b.min.y as i64 + gy as i64);
                    if px < 0 || py < 0 || px as usize >= width || py as usize >= height {
                        return;
                    }
                    let p = &mut buffer[py as usize * width + px as usize];
                    *p = blend_white(*p, coverage);
                });
            }
        }
    }
}

/// `pixel` (0RGB) moved toward white by `coverage`.
fn blend_white(pixel: u32, coverage: f32) -> u32 {
    let a = (coverage.clamp(0.0, 1.0) * 255.0) as u32;
    let mix = |c: u32| (c * (255 - a) + 255 * a) / 255;
    let (r, g, b) = ((pixel >> 16) & 0xff, (pixel >> 8) & 0xff, pixel & 0xff);
    (mix(r) << 16) | (mix(g) << 8) | mix(b)
}

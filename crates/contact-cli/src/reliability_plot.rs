//! The reliability diagram of `contactid eval --reliability FILE.png`: for each method, per bin of predicted
//! probability, the fraction of candidates that were within 1 cm of the truth (dots, area ∝ candidates in
//! the bin) against the bin's mean probability; a calibrated method lies on the diagonal. Drawn on a small
//! raster with a 5×7 bitmap font, so no plotting library is needed.

use std::path::Path;

use contact_core::evaluation::Reliability;

use contact_logs::output_files;

use crate::error::Error;

const SIZE: usize = 480;
const MARGIN: usize = 60;
const WHITE: [u8; 3] = [255, 255, 255];
const GREY: [u8; 3] = [200, 200, 200];
const BLACK: [u8; 3] = [0, 0, 0];
/// One colour per method, in the order given.
const COLOURS: [[u8; 3]; 3] = [[214, 39, 40], [31, 119, 180], [44, 160, 44]];

struct Canvas {
    pixels: Vec<u8>,
}

impl Canvas {
    fn new() -> Self {
        Self {
            pixels: WHITE.repeat(SIZE * SIZE),
        }
    }

    fn set(&mut self, x: i64, y: i64, colour: [u8; 3]) {
        if (0..SIZE as i64).contains(&x) && (0..SIZE as i64).contains(&y) {
            let at = 3 * (y as usize * SIZE + x as usize);
            self.pixels[at..at + 3].copy_from_slice(&colour);
        }
    }

    fn line(&mut self, (x0, y0): (f64, f64), (x1, y1): (f64, f64), colour: [u8; 3]) {
        let steps = (x1 - x0).abs().max((y1 - y0).abs()).ceil().max(1.0) as usize;
        for s in 0..=steps {
            let t = s as f64 / steps as f64;
            self.set(
                (x0 + (x1 - x0) * t).round() as i64,
                (y0 + (y1 - y0) * t).round() as i64,
                colour,
            );
        }
    }

    fn disc(&mut self, (cx, cy): (f64, f64), radius: f64, colour: [u8; 3]) {
        let r = radius.ceil() as i64;
        for dy in -r..=r {
            for dx in -r..=r {
                if ((dx * dx + dy * dy) as f64) <= radius * radius {
                    self.set(cx.round() as i64 + dx, cy.round() as i64 + dy, colour);
                }
            }
        }
    }

    /// `text` in the 5×7 font scaled by 2, its top-left corner at (x, y).
    fn text(&mut self, x: usize, y: usize, text: &str, colour: [u8; 3]) {
        for (i, ch) in text.chars().enumerate() {
            let Some(rows) = glyph(ch) else {
                continue;
            };
            for (r, bits) in rows.iter().enumerate() {
                for c in 0..5 {
                    if bits & (0x10 >> c) != 0 {
                        for (sx, sy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                            self.set(
                                (x + 12 * i + 2 * c + sx) as i64,
                                (y + 2 * r + sy) as i64,
                                colour,
                            );
                        }
                    }
                }
            }
        }
    }
}

/// Pixel of a probability pair: x right, y up, inside the margins.
fn to_pixel(p: f64, q: f64) -> (f64, f64) {
    let span = (SIZE - 2 * MARGIN) as f64;
    (MARGIN as f64 + p * span, (SIZE - MARGIN) as f64 - q * span)
}

/// Writes the diagram of `methods` to `path` (PNG, RGB), through its partial file; `force` replaces a
/// partial file left by a killed run.
pub fn write(path: &Path, methods: &[Reliability], force: bool) -> Result<(), Error> {
    let mut canvas = Canvas::new();
    for tick in 0..=10 {
        let v = tick as f64 / 10.0;
        canvas.line(to_pixel(v, 0.0), to_pixel(v, 1.0), GREY);
        canvas.line(to_pixel(0.0, v), to_pixel(1.0, v), GREY);
    }
    canvas.line(to_pixel(0.0, 0.0), to_pixel(1.0, 1.0), BLACK);
    canvas.line(to_pixel(0.0, 0.0), to_pixel(1.0, 0.0), BLACK);
    canvas.line(to_pixel(0.0, 0.0), to_pixel(0.0, 1.0), BLACK);
    for (v, label) in [(0.0, "0"), (0.5, "0.5"), (1.0, "1")] {
        let (x, y) = to_pixel(v, 0.0);
        canvas.text(x as usize - 6 * label.len(), y as usize + 6, label, BLACK);
        let (x, y) = to_pixel(0.0, v);
        canvas.text(
            x as usize - 12 * label.len() - 6,
            y as usize - 7,
            label,
            BLACK,
        );
    }
    canvas.text(MARGIN + 60, SIZE - 24, "PREDICTED PROBABILITY", BLACK);
    canvas.text(4, 8, "OBSERVED: WITHIN 1 CM", BLACK);
    let most = methods
        .iter()
        .flat_map(|m| m.bins.iter().map(|b| b.count))
        .max()
        .unwrap_or(1)
        .max(1) as f64;
    for (m, (method, colour)) in methods.iter().zip(COLOURS.iter().cycle()).enumerate() {
        let mut previous = None;
        for bin in method.bins.iter().filter(|b| b.count > 0) {
            let at = to_pixel(bin.mean_probability, bin.hit_rate);
            if let Some(from) = previous {
                canvas.line(from, at, *colour);
            }
            canvas.disc(at, 2.0 + 8.0 * (bin.count as f64 / most).sqrt(), *colour);
            previous = Some(at);
        }
        let legend = format!(
            "{} ECE {:.3}",
            method.method.as_str().to_uppercase(),
            method.expected_calibration_error
        );
        canvas.text(MARGIN + 10, MARGIN + 10 + 20 * m, &legend, *colour);
    }
    let mut png_bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut png_bytes, SIZE as u32, SIZE as u32);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder
        .write_header()
        .and_then(|mut writer| writer.write_image_data(&canvas.pixels))
        .map_err(|source| Error::Png {
            path: path.to_path_buf(),
            source,
        })?;
    Ok(output_files::write_file(path, &png_bytes, force)?)
}

/// Rows of the 5×7 glyph of `ch` (bit 4 leftmost), for the characters the diagram writes.
fn glyph(ch: char) -> Option<[u8; 7]> {
    Some(match ch.to_ascii_uppercase() {
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        '.' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C],
        ':' => [0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00],
        'A' => [0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'B' => [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E],
        'C' => [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E],
        'D' => [0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C],
        'E' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F],
        'H' => [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'I' => [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
        'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
        'M' => [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
        'N' => [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
        'O' => [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'P' => [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10],
        'R' => [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
        'S' => [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E],
        'T' => [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'V' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04],
        'W' => [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A],
        'Y' => [0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04],
        _ => return None,
    })
}

//! An RGB picture to draw on (rectangles, anti-aliased lines, text) and save as PNG through the
//! `image` crate.

use super::font;
use crate::io::write_atomic;
use crate::{Error, Result};
use std::io::Write;
use std::path::Path;

/// An 8-bit sRGB colour.
pub type Rgb = [u8; 3];

/// Largest width or height of a picture.
pub const MAX_SIDE: usize = 16384;
/// Largest number of pixels of a picture.
pub const MAX_PIXELS: usize = 1 << 26;

/// Pixels in rows, top row first.
#[derive(Clone, Debug, PartialEq)]
pub struct Canvas {
    /// Pixels per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// The pixels, rows top first.
    pub pixels: Vec<Rgb>,
}

impl Canvas {
    /// A `width`×`height` picture filled with `background`; fails when either side is 0 or
    /// above [`MAX_SIDE`], or there are more than [`MAX_PIXELS`] pixels.
    pub fn new(width: usize, height: usize, background: Rgb) -> Result<Canvas> {
        check_size(width, height)?;
        Ok(Canvas {
            width,
            height,
            pixels: vec![background; width * height],
        })
    }

    /// The pixel at `(x, y)`; black outside.
    pub fn get(&self, x: usize, y: usize) -> Rgb {
        if x < self.width && y < self.height {
            self.pixels[y * self.width + x]
        } else {
            [0; 3]
        }
    }

    /// Sets a pixel; outside the picture nothing happens.
    pub fn set(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let w = self.width;
            self.pixels[y as usize * w + x as usize] = c;
        }
    }

    /// Mixes `c` into a pixel with opacity `alpha` in [0, 1].
    pub fn blend(&mut self, x: i64, y: i64, c: Rgb, alpha: f64) {
        if x < 0 || y < 0 || x as usize >= self.width || y as usize >= self.height {
            return;
        }
        let a = alpha.clamp(0.0, 1.0);
        let w = self.width;
        let p = &mut self.pixels[y as usize * w + x as usize];
        for k in 0..3 {
            p[k] = (p[k] as f64 * (1.0 - a) + c[k] as f64 * a).round() as u8;
        }
    }

    /// Fills the rectangle with top-left `(x, y)`, clipped to the picture.
    pub fn fill_rect(&mut self, x: i64, y: i64, w: i64, h: i64, c: Rgb) {
        let x0 = x.max(0);
        let y0 = y.max(0);
        let x1 = (x + w).min(self.width as i64);
        let y1 = (y + h).min(self.height as i64);
        for yy in y0..y1 {
            for xx in x0..x1 {
                self.pixels[yy as usize * self.width + xx as usize] = c;
            }
        }
    }

    /// A one-pixel rectangle outline.
    pub fn stroke_rect(&mut self, x: i64, y: i64, w: i64, h: i64, c: Rgb) {
        self.fill_rect(x, y, w, 1, c);
        self.fill_rect(x, y + h - 1, w, 1, c);
        self.fill_rect(x, y, 1, h, c);
        self.fill_rect(x + w - 1, y, 1, h, c);
    }

    /// An anti-aliased line `width` pixels wide with round ends; coordinates are pixel centres.
    pub fn line(&mut self, a: [f64; 2], b: [f64; 2], width: f64, c: Rgb) {
        let r = (width / 2.0).max(0.5);
        if !(a.iter().chain(&b).all(|v| v.is_finite())) {
            return;
        }
        let lim = 4.0 * MAX_SIDE as f64;
        let clampv = |v: f64| v.clamp(-lim, lim);
        let (a, b) = ([clampv(a[0]), clampv(a[1])], [clampv(b[0]), clampv(b[1])]);
        let x0 = (a[0].min(b[0]) - r - 1.0).floor().max(0.0) as i64;
        let x1 = (a[0].max(b[0]) + r + 1.0)
            .ceil()
            .min(self.width as f64 - 1.0) as i64;
        let y0 = (a[1].min(b[1]) - r - 1.0).floor().max(0.0) as i64;
        let y1 = (a[1].max(b[1]) + r + 1.0)
            .ceil()
            .min(self.height as f64 - 1.0) as i64;
        let d = [b[0] - a[0], b[1] - a[1]];
        let len2 = d[0] * d[0] + d[1] * d[1];
        for y in y0..=y1 {
            for x in x0..=x1 {
                let p = [x as f64 - a[0], y as f64 - a[1]];
                let t = if len2 > 0.0 {
                    ((p[0] * d[0] + p[1] * d[1]) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let q = [p[0] - t * d[0], p[1] - t * d[1]];
                let dist = (q[0] * q[0] + q[1] * q[1]).sqrt();
                let cover = (r + 0.5 - dist).clamp(0.0, 1.0);
                if cover > 0.0 {
                    self.blend(x, y, c, cover);
                }
            }
        }
    }

    /// A polyline through `points`.
    pub fn polyline(&mut self, points: &[[f64; 2]], width: f64, c: Rgb) {
        for w in points.windows(2) {
            self.line(w[0], w[1], width, c);
        }
    }

    /// Draws `text` in the built-in [`font`] with its top-left corner at `(x, y)`; returns
    /// its width.
    pub fn text(&mut self, x: i64, y: i64, text: &str, scale: usize, c: Rgb) -> usize {
        font::draw(self, x, y, text, scale, c)
    }

    /// Copies `other` with its top-left corner at `(x, y)`, clipped.
    pub fn blit(&mut self, other: &Canvas, x: i64, y: i64) {
        for yy in 0..other.height {
            for xx in 0..other.width {
                self.set(
                    x + xx as i64,
                    y + yy as i64,
                    other.pixels[yy * other.width + xx],
                );
            }
        }
    }

    /// The picture as PNG bytes.
    pub fn png_bytes(&self) -> Result<Vec<u8>> {
        check_size(self.width, self.height)?;
        if self.pixels.len() != self.width * self.height {
            return Err(Error::invalid(
                "picture: pixel count does not match its size",
            ));
        }
        let raw: Vec<u8> = self.pixels.iter().flatten().copied().collect();
        let img = image::RgbImage::from_raw(self.width as u32, self.height as u32, raw)
            .ok_or_else(|| Error::invalid("picture: pixel count does not match its size"))?;
        let mut out = std::io::Cursor::new(Vec::new());
        img.write_to(&mut out, image::ImageFormat::Png)
            .map_err(|e| Error::invalid(format!("PNG encoding failed: {e}")))?;
        Ok(out.into_inner())
    }

    /// Writes the picture to `path` as PNG.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        let bytes = self.png_bytes()?;
        write_atomic(path, |w: &mut dyn Write| w.write_all(&bytes))
    }
}

/// Fails when a `width`×`height` picture would be empty or above the limits.
pub fn check_size(width: usize, height: usize) -> Result<()> {
    if width == 0 || height == 0 {
        return Err(Error::invalid(format!(
            "picture size {width}x{height} has no pixels"
        )));
    }
    if width > MAX_SIDE || height > MAX_SIDE || width * height > MAX_PIXELS {
        return Err(Error::TooLarge(format!(
            "picture size {width}x{height} is above the limit ({MAX_SIDE} a side, {MAX_PIXELS} pixels)"
        )));
    }
    Ok(())
}

/// Linear interpolation between two colours, `t` in [0, 1].
pub fn mix(a: Rgb, b: Rgb, t: f64) -> Rgb {
    let t = t.clamp(0.0, 1.0);
    [0, 1, 2].map(|k| (a[k] as f64 + (b[k] as f64 - a[k] as f64) * t).round() as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_round_trip_and_limits() {
        let mut c = Canvas::new(7, 5, [10, 20, 30]).unwrap();
        c.fill_rect(2, 1, 3, 2, [200, 0, 0]);
        c.line([0.0, 4.0], [6.0, 4.0], 1.0, [0, 255, 0]);
        let png = c.png_bytes().unwrap();
        let back = image::load_from_memory(&png).unwrap().to_rgb8();
        assert_eq!((back.width(), back.height()), (7, 5));
        assert_eq!(back.get_pixel(3, 2).0, [200, 0, 0]);
        assert_eq!(back.get_pixel(0, 0).0, [10, 20, 30]);
        assert_eq!(back.get_pixel(3, 4).0, [0, 255, 0]);
        assert!(Canvas::new(0, 5, [0; 3]).is_err());
        assert!(Canvas::new(MAX_SIDE + 1, 1, [0; 3]).is_err());
        // Drawing off the picture is clipped, not a panic.
        c.fill_rect(-10, -10, 100, 3, [1; 3]);
        c.line([-1e30, 0.0], [f64::NAN, 2.0], 3.0, [1; 3]);
        c.text(-50, 3, "clip", 2, [1; 3]);
    }
}

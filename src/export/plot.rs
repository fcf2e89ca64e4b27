//! Line plots as PNG (for rate–distortion curves such as bytes against PSNR): axes, ticks with
//! labels, a linear or logarithmic x axis, several named series with markers, and a legend.

use super::canvas::{Canvas, Rgb};
use super::font;
use super::slice::fmt_num;
use crate::{Error, Result};
use std::path::Path;

/// One named curve.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub name: String,
    /// `(x, y)` points, drawn in order; non-finite points break the line.
    pub points: Vec<[f64; 2]>,
    /// Line colour; `None` takes the next of [`PALETTE`].
    pub colour: Option<Rgb>,
}

/// A plot to draw.
#[derive(Clone, Debug, PartialEq)]
pub struct Plot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// Logarithmic x axis (every x must then be positive).
    pub log_x: bool,
    pub series: Vec<Series>,
    pub width: usize,
    pub height: usize,
}

impl Default for Plot {
    fn default() -> Self {
        Plot {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            log_x: false,
            series: Vec::new(),
            width: 900,
            height: 600,
        }
    }
}

/// Series colours, in order.
pub const PALETTE: [Rgb; 8] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
];

const INK: Rgb = [35, 35, 35];
const GRID: Rgb = [228, 228, 228];

/// Tick positions for `[lo, hi]`: steps of 1, 2 or 5 times a power of ten, about `target` of them.
pub fn linear_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return vec![lo];
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let p = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * p)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// Tick positions of a logarithmic axis: 1, 2 and 5 times each power of ten in range (only
/// the powers when there are many decades).
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return vec![lo];
    }
    let (d0, d1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let mults: &[f64] = if d1 - d0 > 4 {
        &[1.0]
    } else {
        &[1.0, 2.0, 5.0]
    };
    let mut out = Vec::new();
    for d in d0..=d1 {
        for m in mults {
            let v = m * 10f64.powi(d);
            if v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9) {
                out.push(v);
            }
        }
    }
    out
}

/// A compact label: `500`, `2k`, `1.5M`.
pub fn si_label(v: f64) -> String {
    let a = v.abs();
    if a >= 1e6 {
        format!("{}M", fmt_num(v / 1e6))
    } else if a >= 1e3 {
        format!("{}k", fmt_num(v / 1e3))
    } else {
        fmt_num(v)
    }
}

/// Text of a linear tick whose step is `step`: as many decimals as the step needs.
fn tick_label(v: f64, step: f64) -> String {
    let decimals = (0..6)
        .find(|&d| {
            let m = step * 10f64.powi(d as i32);
            (m - m.round()).abs() < 1e-6 * m.abs().max(1.0)
        })
        .unwrap_or(6);
    let t = format!("{v:.decimals$}");
    if t == "-0" {
        "0".into()
    } else {
        t
    }
}

impl Plot {
    /// Draws the plot. Fails when no series has a finite point, or on a logarithmic axis with
    /// an x that is not positive.
    pub fn render(&self) -> Result<Canvas> {
        let pts: Vec<[f64; 2]> = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().copied())
            .filter(|p| p[0].is_finite() && p[1].is_finite())
            .collect();
        if pts.is_empty() {
            return Err(Error::invalid("plot: no finite points to draw"));
        }
        if self.log_x {
            if let Some(p) = pts.iter().find(|p| p[0] <= 0.0) {
                return Err(Error::invalid(format!(
                    "plot: x = {} cannot go on a logarithmic axis",
                    p[0]
                )));
            }
        }
        let mut c = Canvas::new(self.width, self.height, [255; 3])?;
        let s = if self.width >= 700 { 2 } else { 1 };
        let th = font::text_height(s) as i64;

        let (mut x0, mut x1) = minmax(pts.iter().map(|p| p[0]));
        let (mut y0, mut y1) = minmax(pts.iter().map(|p| p[1]));
        if self.log_x {
            x0 = x0.log10();
            x1 = x1.log10();
        }
        pad(&mut x0, &mut x1, 0.04);
        pad(&mut y0, &mut y1, 0.06);
        let fx = |x: f64| if self.log_x { x.log10() } else { x };

        let yt = linear_ticks(y0, y1, 6);
        let ystep = if yt.len() > 1 { yt[1] - yt[0] } else { 1.0 };
        let ylabels: Vec<String> = yt.iter().map(|&v| tick_label(v, ystep)).collect();
        let ylw = ylabels
            .iter()
            .map(|l| font::text_width(l, s))
            .max()
            .unwrap_or(0) as i64;

        let left = 16 + th + 10 + ylw + 10;
        let right = self.width as i64 - 24;
        let top = if self.title.is_empty() {
            20
        } else {
            20 + th + 16
        };
        let bottom = self.height as i64 - (14 + th + 12 + th + 14);
        if right - left < 40 || bottom - top < 40 {
            return Err(Error::invalid(format!(
                "plot: {}x{} is too small to draw in",
                self.width, self.height
            )));
        }
        let px = |x: f64| left as f64 + (fx(x) - x0) / (x1 - x0) * (right - left) as f64;
        let py = |y: f64| bottom as f64 - (y - y0) / (y1 - y0) * (bottom - top) as f64;

        // Grid and ticks.
        let xt: Vec<f64> = if self.log_x {
            log_ticks(10f64.powf(x0), 10f64.powf(x1))
        } else {
            linear_ticks(x0, x1, 7)
        };
        let xstep = if xt.len() > 1 { xt[1] - xt[0] } else { 1.0 };
        let mut last_label_end = i64::MIN;
        for &t in &xt {
            let x = px(t).round() as i64;
            c.fill_rect(x, top, 1, bottom - top, GRID);
            c.fill_rect(x, bottom, 1, 6, INK);
            let label = if self.log_x {
                si_label(t)
            } else {
                tick_label(t, xstep)
            };
            let lw = font::text_width(&label, s) as i64;
            if x - lw / 2 > last_label_end + 6 {
                c.text(x - lw / 2, bottom + 12, &label, s, INK);
                last_label_end = x + lw / 2;
            }
        }
        for (&t, label) in yt.iter().zip(&ylabels) {
            let y = py(t).round() as i64;
            c.fill_rect(left, y, right - left, 1, GRID);
            c.fill_rect(left - 6, y, 6, 1, INK);
            let lw = font::text_width(label, s) as i64;
            c.text(left - 10 - lw, y - th / 2 + s as i64, label, s, INK);
        }
        c.fill_rect(left, top, 1, bottom - top + 1, INK);
        c.fill_rect(left, bottom, right - left + 1, 1, INK);

        // Series.
        let mut colours = Vec::new();
        let mut next = 0;
        for series in &self.series {
            let col = series.colour.unwrap_or_else(|| {
                let k = PALETTE[next % PALETTE.len()];
                next += 1;
                k
            });
            colours.push(col);
            let mut run: Vec<[f64; 2]> = Vec::new();
            for p in &series.points {
                if p[0].is_finite() && p[1].is_finite() {
                    run.push([px(p[0]), py(p[1])]);
                } else {
                    c.polyline(&run, 2.5, col);
                    run.clear();
                }
            }
            c.polyline(&run, 2.5, col);
            for p in series
                .points
                .iter()
                .filter(|p| p[0].is_finite() && p[1].is_finite())
            {
                disc(&mut c, [px(p[0]), py(p[1])], 3.5, col);
            }
        }

        // Labels.
        if !self.title.is_empty() {
            let tw = font::text_width(&self.title, s) as i64;
            c.text((left + right) / 2 - tw / 2, 20, &self.title, s, INK);
        }
        let xw = font::text_width(&self.x_label, s) as i64;
        c.text(
            (left + right) / 2 - xw / 2,
            self.height as i64 - 14 - th,
            &self.x_label,
            s,
            INK,
        );
        if !self.y_label.is_empty() {
            let w = font::text_width(&self.y_label, s);
            let mut label = Canvas::new(w.max(1), th as usize, [255; 3])?;
            label.text(0, 0, &self.y_label, s, INK);
            let rot = rotate_left(&label);
            c.blit(&rot, 16, (top + bottom) / 2 - w as i64 / 2);
        }

        // Legend in the emptiest corner of the plot area.
        let named: Vec<(usize, &Series)> = self
            .series
            .iter()
            .enumerate()
            .filter(|(_, s)| !s.name.is_empty())
            .collect();
        if !named.is_empty() {
            let row = th + 8;
            let lw = named
                .iter()
                .map(|(_, s)| font::text_width(&s.name, s_scale(s, self)))
                .max()
                .unwrap_or(0) as i64
                + 36
                + 16;
            let lh = row * named.len() as i64 + 8;
            let corners = [
                (left + 12, top + 12),
                (right - 12 - lw, top + 12),
                (left + 12, bottom - 12 - lh),
                (right - 12 - lw, bottom - 12 - lh),
            ];
            let count = |&(cx, cy): &(i64, i64)| {
                self.series
                    .iter()
                    .flat_map(|s| s.points.iter())
                    .filter(|p| p[0].is_finite() && p[1].is_finite())
                    .filter(|p| {
                        let (x, y) = (px(p[0]), py(p[1]));
                        x >= (cx - 20) as f64
                            && x <= (cx + lw + 20) as f64
                            && y >= (cy - 20) as f64
                            && y <= (cy + lh + 20) as f64
                    })
                    .count()
            };
            let &(lx, ly) = corners
                .iter()
                .min_by_key(|k| count(k))
                .unwrap_or(&corners[3]);
            c.fill_rect(lx, ly, lw, lh, [255; 3]);
            c.stroke_rect(lx, ly, lw, lh, [180; 3]);
            for (row_i, (k, series)) in named.iter().enumerate() {
                let y = ly + 8 + row_i as i64 * row + th / 2;
                c.line(
                    [(lx + 8) as f64, y as f64 - 1.0],
                    [(lx + 36) as f64, y as f64 - 1.0],
                    2.5,
                    colours[*k],
                );
                disc(&mut c, [(lx + 22) as f64, y as f64 - 1.0], 3.5, colours[*k]);
                c.text(lx + 44, y - th / 2 + s as i64, &series.name, s, INK);
            }
        }
        Ok(c)
    }

    /// Draws the plot to `path` as PNG.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        self.render()
            .map_err(|e| match e {
                Error::Invalid(m) => Error::Invalid(format!("{}: {m}", path.display())),
                other => other,
            })?
            .write_png(path)
    }
}

fn s_scale(_s: &Series, p: &Plot) -> usize {
    if p.width >= 700 {
        2
    } else {
        1
    }
}

fn minmax(v: impl Iterator<Item = f64>) -> (f64, f64) {
    v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    })
}

/// Widens `[lo, hi]` by `frac` of its length on each side (or by 1 when it is a point).
fn pad(lo: &mut f64, hi: &mut f64, frac: f64) {
    let span = *hi - *lo;
    if span <= 0.0 {
        let d = if lo.abs() > 0.0 { lo.abs() * 0.1 } else { 1.0 };
        *lo -= d;
        *hi += d;
    } else {
        *lo -= span * frac;
        *hi += span * frac;
    }
}

/// An anti-aliased filled disc.
fn disc(c: &mut Canvas, at: [f64; 2], r: f64, col: Rgb) {
    let (x0, x1) = (
        (at[0] - r - 1.0).floor() as i64,
        (at[0] + r + 1.0).ceil() as i64,
    );
    let (y0, y1) = (
        (at[1] - r - 1.0).floor() as i64,
        (at[1] + r + 1.0).ceil() as i64,
    );
    for y in y0..=y1 {
        for x in x0..=x1 {
            let d = ((x as f64 - at[0]).powi(2) + (y as f64 - at[1]).powi(2)).sqrt();
            let cover = (r + 0.5 - d).clamp(0.0, 1.0);
            if cover > 0.0 {
                c.blend(x, y, col, cover);
            }
        }
    }
}

/// The picture turned a quarter turn anticlockwise (for a vertical axis label).
fn rotate_left(src: &Canvas) -> Canvas {
    let mut out = Canvas {
        width: src.height,
        height: src.width,
        pixels: vec![[255; 3]; src.width * src.height],
    };
    for y in 0..src.height {
        for x in 0..src.width {
            out.pixels[(src.width - 1 - x) * out.width + y] = src.pixels[y * src.width + x];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_nice() {
        assert_eq!(
            linear_ticks(0.0, 10.0, 5),
            vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]
        );
        assert_eq!(linear_ticks(31.0, 49.0, 6), vec![35.0, 40.0, 45.0]);
        assert_eq!(log_ticks(900.0, 30000.0), vec![1e3, 2e3, 5e3, 1e4, 2e4]);
        assert_eq!(si_label(2000.0), "2k");
        assert_eq!(si_label(1.5e6), "1.5M");
        assert_eq!(tick_label(37.5, 2.5), "37.5");
    }

    #[test]
    fn draws_series_in_their_colours() {
        let plot = Plot {
            title: "bunny".into(),
            x_label: "bytes".into(),
            y_label: "PSNR (dB)".into(),
            log_x: true,
            series: vec![
                Series {
                    name: "surface".into(),
                    points: vec![[1000.0, 30.0], [4000.0, 40.0], [16000.0, 50.0]],
                    colour: None,
                },
                Series {
                    name: "none".into(),
                    points: vec![[1000.0, 28.0], [4000.0, 35.0], [16000.0, 47.0]],
                    colour: Some([200, 0, 0]),
                },
            ],
            ..Plot::default()
        };
        let c = plot.render().unwrap();
        assert_eq!((c.width, c.height), (900, 600));
        let count = |col: Rgb| c.pixels.iter().filter(|&&p| p == col).count();
        assert!(count(PALETTE[0]) > 200, "first series drawn");
        assert!(count([200, 0, 0]) > 200, "second series drawn");
        assert!(count(INK) > 1000, "axes and labels drawn");
        let bad = Plot {
            series: vec![Series {
                name: "x".into(),
                points: vec![[0.0, 1.0]],
                colour: None,
            }],
            ..plot.clone()
        };
        assert!(bad.render().is_err());
        let empty = Plot {
            series: vec![],
            ..plot
        };
        assert!(empty.render().is_err());
    }
}

//! Axis-aligned slices of a distance volume, and their pictures: a diverging colour map
//! (blue inside, red outside), the zero contour, faint isolines, a scale bar in cells and a
//! colour key.

use super::canvas::{mix, Canvas, Rgb};
use super::font;
use crate::{Error, Result, Volume};

/// The axis a slice is taken across.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Axis {
    /// Across x: a y–z picture.
    X,
    /// Across y: an x–z picture.
    Y,
    /// Across z: an x–y picture.
    Z,
}

impl Axis {
    /// 0, 1 or 2.
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }
    /// "x", "y" or "z".
    pub fn name(self) -> &'static str {
        ["x", "y", "z"][self.index()]
    }
    /// The volume axes along the picture's width and height: (x, y) across z, (x, z) across
    /// y, (y, z) across x.
    pub fn plane(self) -> (usize, usize) {
        match self {
            Axis::X => (1, 2),
            Axis::Y => (0, 2),
            Axis::Z => (0, 1),
        }
    }
}

/// One slice: `width`×`height` samples in rows, top row first (the top row is the largest
/// coordinate along the vertical axis, so the picture is seen with that axis pointing up).
#[derive(Clone, Debug, PartialEq)]
pub struct Slice {
    /// The axis the slice is across.
    pub axis: Axis,
    /// Sample index along that axis.
    pub index: usize,
    /// Samples per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Cell width of the volume, in its units.
    pub cell: f64,
    /// Signed distance, negative inside, in the volume's units.
    pub data: Vec<f32>,
}

impl Slice {
    /// The sample at column `u`, row `r` (top row 0).
    pub fn at(&self, u: usize, r: usize) -> f32 {
        self.data[r * self.width + u]
    }

    /// A name for the slice, such as `z042`.
    pub fn name(&self) -> String {
        format!("{}{:03}", self.axis.name(), self.index)
    }
}

/// Slice `index` of `vol` across `axis`.
pub fn slice(vol: &Volume<f32>, axis: Axis, index: usize) -> Result<Slice> {
    let g = vol.grid;
    if vol.data.len() != g.checked_len()? {
        return Err(Error::invalid(
            "slice: volume sample count does not match its grid",
        ));
    }
    let n = g.dims[axis.index()];
    if index >= n {
        return Err(Error::invalid(format!(
            "slice {index} across {} is out of range: the volume has {n} (0..={})",
            axis.name(),
            n.saturating_sub(1)
        )));
    }
    let (ua, va) = axis.plane();
    let (w, h) = (g.dims[ua], g.dims[va]);
    let mut data = Vec::with_capacity(w * h);
    for r in 0..h {
        let v = h - 1 - r;
        for u in 0..w {
            let mut ijk = [0usize; 3];
            ijk[axis.index()] = index;
            ijk[ua] = u;
            ijk[va] = v;
            data.push(vol.get(ijk[0], ijk[1], ijk[2]));
        }
    }
    Ok(Slice {
        axis,
        index,
        width: w,
        height: h,
        cell: g.h,
        data,
    })
}

/// Every slice of `vol` across `axis`, in order.
pub fn all_slices(vol: &Volume<f32>, axis: Axis) -> Result<Vec<Slice>> {
    (0..vol.grid.dims[axis.index()])
        .map(|k| slice(vol, axis, k))
        .collect()
}

/// How a slice picture is drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct SliceStyle {
    /// Picture pixels per cell; `None` makes the longer side about 720 pixels.
    pub pixels_per_cell: Option<f64>,
    /// Distance, in cells, shown at full colour; `None` is the largest |distance| in the slice.
    pub range: Option<f64>,
    /// Isoline spacing in cells (0 for none); `None` picks one from the range.
    pub isolines: Option<f64>,
    /// Title, key and scale bar below the picture.
    pub legend: bool,
}

impl Default for SliceStyle {
    fn default() -> Self {
        SliceStyle {
            pixels_per_cell: None,
            range: None,
            isolines: None,
            legend: true,
        }
    }
}

/// Moreland's cool-warm diverging map at nine evenly spaced points, from -1 to +1.
const COOL_WARM: [Rgb; 9] = [
    [59, 76, 192],
    [98, 130, 234],
    [141, 176, 254],
    [184, 208, 249],
    [221, 221, 221],
    [245, 196, 173],
    [244, 154, 123],
    [222, 96, 77],
    [180, 4, 38],
];

/// The diverging colour of `t` in [-1, 1] (clamped; NaN is mid grey).
pub fn diverging(t: f64) -> Rgb {
    if t.is_nan() {
        return [128; 3];
    }
    let s = (t.clamp(-1.0, 1.0) + 1.0) * 4.0;
    let i = (s.floor() as usize).min(7);
    mix(COOL_WARM[i], COOL_WARM[i + 1], s - i as f64)
}

/// A "nice" number near `x`: 1, 2 or 5 times a power of ten, not above `x`.
pub fn nice_below(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return 1.0;
    }
    let p = 10f64.powf(x.log10().floor());
    let m = x / p;
    let f = if m >= 5.0 {
        5.0
    } else if m >= 2.0 {
        2.0
    } else {
        1.0
    };
    f * p
}

/// The picture of `s` in `style`.
pub fn picture(s: &Slice, style: &SliceStyle) -> Result<Canvas> {
    if s.width == 0 || s.height == 0 || s.data.len() != s.width * s.height {
        return Err(Error::invalid(
            "slice: sample count does not match its size",
        ));
    }
    if !(s.cell.is_finite() && s.cell > 0.0) {
        return Err(Error::invalid(format!(
            "slice: cell width {} must be positive",
            s.cell
        )));
    }
    let longest = s.width.max(s.height) as f64;
    let ppc = match style.pixels_per_cell {
        Some(p) if p.is_finite() && p > 0.0 => p,
        Some(p) => {
            return Err(Error::invalid(format!(
                "slice: {p} pixels per cell must be positive"
            )))
        }
        None => (720.0 / longest).max(1.0),
    };
    let pw = (s.width as f64 * ppc).round() as usize;
    let ph = (s.height as f64 * ppc).round() as usize;
    super::canvas::check_size(pw.max(LEGEND_WIDTH), ph + 64)?;

    // Distances in cells.
    let cells: Vec<f64> = s.data.iter().map(|&d| d as f64 / s.cell).collect();
    // Full colour at `range` cells; without one, at the deepest inside and farthest outside
    // sample separately, so a thin shape in a large box still shows its inside.
    let (neg, pos) = match style.range {
        Some(r) if r.is_finite() && r > 0.0 => (r, r),
        Some(r) => {
            return Err(Error::invalid(format!(
                "slice: colour range {r} cells must be positive"
            )))
        }
        None => {
            let fin = || cells.iter().filter(|v| v.is_finite());
            (
                fin().fold(0.0f64, |m, v| m.max(-v)).max(1.0),
                fin().fold(0.0f64, |m, v| m.max(*v)).max(1.0),
            )
        }
    };
    let range = neg.max(pos);
    let spacing = match style.isolines {
        Some(v) if v.is_finite() && v >= 0.0 => v,
        Some(v) => {
            return Err(Error::invalid(format!(
                "slice: isoline spacing {v} cells must not be negative"
            )))
        }
        None => nice_below(range / 6.0),
    };

    // Bilinear field at every pixel centre, in cells.
    let sample = |x: f64, y: f64| -> f64 {
        let fx = (x / ppc - 0.5).clamp(0.0, (s.width - 1) as f64);
        let fy = (y / ppc - 0.5).clamp(0.0, (s.height - 1) as f64);
        let (x0, y0) = (fx.floor() as usize, fy.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(s.width - 1), (y0 + 1).min(s.height - 1));
        let (tx, ty) = (fx - x0 as f64, fy - y0 as f64);
        let c = |u: usize, r: usize| cells[r * s.width + u];
        let top = c(x0, y0) * (1.0 - tx) + c(x1, y0) * tx;
        let bot = c(x0, y1) * (1.0 - tx) + c(x1, y1) * tx;
        top * (1.0 - ty) + bot * ty
    };
    let mut field = vec![0f64; pw * ph];
    for y in 0..ph {
        for x in 0..pw {
            field[y * pw + x] = sample(x as f64 + 0.5, y as f64 + 0.5);
        }
    }

    let legend_h = if style.legend { 64 } else { 0 };
    // A narrow slice is centred on a picture wide enough for the legend.
    let cw = if style.legend {
        pw.max(LEGEND_WIDTH)
    } else {
        pw
    };
    let ox = (cw - pw) / 2;
    let mut c = Canvas::new(cw, ph + legend_h, [255; 3])?;
    let at = |x: usize, y: usize| field[y.min(ph - 1) * pw + x.min(pw - 1)];
    for y in 0..ph {
        for x in 0..pw {
            let v = at(x, y);
            let mut col = diverging(if v < 0.0 { v / neg } else { v / pos });
            // Gradient in cells per pixel, for contour widths measured in pixels.
            let gx = (at(x + 1, y) - at(x.saturating_sub(1), y)) / 2.0;
            let gy = (at(x, y + 1) - at(x, y.saturating_sub(1))) / 2.0;
            let g = (gx * gx + gy * gy).sqrt().max(1e-9);
            if spacing > 0.0 && v.is_finite() {
                let k = (v / spacing).round();
                if k != 0.0 {
                    let d = (v - k * spacing).abs() / g;
                    let cover = (1.0 - d).clamp(0.0, 1.0) * 0.35;
                    col = mix(col, [40, 40, 40], cover);
                }
            }
            if v.is_finite() {
                let d = v.abs() / g;
                let cover = (1.6 - d).clamp(0.0, 1.0);
                col = mix(col, [0, 0, 0], cover);
            }
            c.pixels[y * cw + ox + x] = col;
        }
    }
    if style.legend {
        draw_legend(&mut c, ph, ppc, (neg, pos), s);
    }
    Ok(c)
}

/// Narrowest picture with a legend.
const LEGEND_WIDTH: usize = 520;

/// Scale bar (left), title (middle) and colour key (right) in the strip below the slice.
fn draw_legend(c: &mut Canvas, top: usize, ppc: f64, (neg, pos): (f64, f64), s: &Slice) {
    let ink = [30, 30, 30];
    let y0 = top as i64 + 14;
    // Scale bar: a nice number of cells about a fifth of the width.
    let bar_cells = nice_below((c.width as f64 / 5.0 / ppc).max(1.0));
    let bar_px = (bar_cells * ppc).round() as i64;
    let x0 = 12;
    c.fill_rect(x0, y0 + 6, bar_px, 4, ink);
    c.fill_rect(x0, y0, 2, 16, ink);
    c.fill_rect(x0 + bar_px - 2, y0, 2, 16, ink);
    let label = format!(
        "{} cell{}",
        fmt_num(bar_cells),
        if bar_cells == 1.0 { "" } else { "s" }
    );
    c.text(x0, y0 + 24, &label, 2, ink);

    // Colour key: a ramp from -range to +range.
    let key_w = (c.width as i64 / 3).clamp(60, 260);
    let kx = c.width as i64 - key_w - 12;
    for i in 0..key_w {
        let t = 2.0 * i as f64 / (key_w - 1).max(1) as f64 - 1.0;
        c.fill_rect(kx + i, y0, 1, 16, diverging(t));
    }
    c.fill_rect(kx + key_w / 2 - 1, y0, 2, 16, [0; 3]);
    c.stroke_rect(kx, y0, key_w, 16, ink);
    let lo = format!("-{}", fmt_num(neg));
    let hi = format!("+{}", fmt_num(pos));
    c.text(kx, y0 + 24, &lo, 2, ink);
    let hw = font::text_width(&hi, 2) as i64;
    c.text(kx + key_w - hw, y0 + 24, &hi, 2, ink);

    // Title between them when it fits.
    let title = format!("{} = {}", s.axis.name(), s.index);
    let tw = font::text_width(&title, 2) as i64;
    let mid = (x0 + bar_px.max(font::text_width(&label, 2) as i64) + kx) / 2;
    if mid - tw / 2 > x0 + bar_px + 8 && mid + tw / 2 < kx - 8 {
        c.text(mid - tw / 2, y0 + 4, &title, 2, ink);
    }
}

/// A short decimal: no trailing zeros, at most three significant decimals.
pub fn fmt_num(v: f64) -> String {
    if v.abs() >= 100.0 || v == v.round() {
        format!("{}", v.round())
    } else {
        let t = format!("{v:.3}");
        let t = t.trim_end_matches('0').trim_end_matches('.');
        if v.abs() >= 10.0 {
            format!("{v:.1}")
        } else {
            t.to_string()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Grid;

    /// A sphere of radius 4 cells in a 12×10×8 grid.
    fn sphere() -> Volume<f32> {
        let grid = Grid {
            origin: [0.0; 3],
            h: 0.5,
            dims: [12, 10, 8],
        };
        let mut v = Volume::filled(grid, 0.0f32);
        for k in 0..8 {
            for j in 0..10 {
                for i in 0..12 {
                    let p = grid.position(i, j, k);
                    let d = ((p[0] - 3.0).powi(2) + (p[1] - 2.5).powi(2) + (p[2] - 2.0).powi(2))
                        .sqrt()
                        - 2.0;
                    v.set(i, j, k, d as f32);
                }
            }
        }
        v
    }

    #[test]
    fn slices_are_oriented_with_the_vertical_axis_up() {
        let v = sphere();
        let s = slice(&v, Axis::Z, 3).unwrap();
        assert_eq!((s.width, s.height), (12, 10));
        // Top row is j = 9.
        assert_eq!(s.at(5, 0), v.get(5, 9, 3));
        assert_eq!(s.at(2, 9), v.get(2, 0, 3));
        let s = slice(&v, Axis::X, 7).unwrap();
        assert_eq!((s.width, s.height), (10, 8));
        assert_eq!(s.at(4, 0), v.get(7, 4, 7));
        let s = slice(&v, Axis::Y, 0).unwrap();
        assert_eq!(s.at(11, 7), v.get(11, 0, 0));
        assert_eq!(all_slices(&v, Axis::Y).unwrap().len(), 10);
        let e = slice(&v, Axis::Z, 8).unwrap_err();
        assert!(e.to_string().contains("out of range"), "{e}");
    }

    #[test]
    fn picture_has_blue_inside_red_outside_and_a_black_contour() {
        let v = sphere();
        let s = slice(&v, Axis::Z, 4).unwrap();
        let style = SliceStyle {
            pixels_per_cell: Some(10.0),
            ..SliceStyle::default()
        };
        let c = picture(&s, &style).unwrap();
        // 120 pixels wide, centred on a picture wide enough for the legend.
        assert_eq!((c.width, c.height), (LEGEND_WIDTH, 100 + 64));
        let ox = (LEGEND_WIDTH - 120) / 2;
        // Centre of the sphere: sample (6, 5) in volume coordinates is row 4 from the top.
        let centre = c.get(ox + 65, 45);
        assert!(centre[2] > centre[0], "inside is blue: {centre:?}");
        let corner = c.get(ox + 115, 5);
        assert!(corner[0] > corner[2], "outside is red: {corner:?}");
        let dark = (0..100)
            .flat_map(|y| (ox..ox + 120).map(move |x| (x, y)))
            .map(|(x, y)| c.get(x, y))
            .filter(|p| p.iter().all(|&v| v < 60))
            .count();
        assert!(dark > 100, "zero contour drawn ({dark} dark pixels)");
        assert!(picture(
            &s,
            &SliceStyle {
                range: Some(-1.0),
                ..style
            }
        )
        .is_err());
    }

    #[test]
    fn colour_map_and_numbers() {
        assert_eq!(diverging(-1.0), COOL_WARM[0]);
        assert_eq!(diverging(0.0), COOL_WARM[4]);
        assert_eq!(diverging(5.0), COOL_WARM[8]);
        assert_eq!(nice_below(37.0), 20.0);
        assert_eq!(nice_below(0.07), 0.05);
        assert_eq!(fmt_num(2.5), "2.5");
        assert_eq!(fmt_num(20.0), "20");
    }
}

//! A procedural test field of any size, computed per sample: [`Mixing`], modelled on the
//! turbulent mixing layer of two fluids of the paper's Fig. 9 (a simulation at
//! 2048×2048×1920). Its isosurface at 0 is the interface between a lower and an upper fluid,
//! perturbed by several octaves of gradient noise, so that at 256³ it already has thousands of
//! components (droplets of one fluid in the other) and handles. Any box is made alone, without
//! disk, and gives exactly the samples the whole grid has there.
//!
//! Named `procedural:mixing:WxHxD[:seed=N]` wherever a field file is accepted ([`parse`]).
//! Coordinates are sample indices: cell 1, origin 0.
//!
//! # The formula (DESIGN.md, "The procedural field")
//!
//! Everything below is integer arithmetic (wrapping `u64`) or IEEE 754 double `+ − × /` on
//! exactly representable operands, in the order written, then one rounding to `f32`; no
//! transcendental function is used, so every machine and thread count gives the same bits.
//! For sample `(i, j, k)` of a `W × H × D` field with seed `S`:
//!
//! ```text
//! f(i,j,k) = f32( (ramp(k) + A · s(i,j,k)) + wall(i,j,k) )
//! ramp(k)  = (k − (D − 1)/2) / L,          L = D / 8           (the interface is z = (D−1)/2)
//! s        = Σ_{o = 0}^{O−1} a_o · n_o(i,j,k), summed from o = 0, starting from 0.0
//! a_0 = 1, a_{o+1} = a_o · G                                   (G = 0.8, A = 3)
//! λ_0      = the largest power of two ≤ D / 4, at least 4;  λ_{o+1} = λ_o / 2;  O octaves:
//!            λ_0, λ_0/2, …, 4   (λ_min = 4 samples, the finest eddies)
//! wall     = K · (1 − d / M) when d < M, else 0;  d = min(i, W−1−i, j, H−1−j, k, D−1−k),
//!            M = 4, K = (D − 1)/(2L) + 2A · Σ a_o + 1
//! ```
//!
//! The wall term makes every sample on the grid's faces at least 1, so the surface of the
//! whole grid is closed (the lower fluid sits in a tank): its genus is defined. `n_o` is
//! gradient noise (Perlin's improved noise, with hashed gradients) of wavelength `λ = λ_o`:
//!
//! ```text
//! mix(z)   = splitmix64's finaliser: z ^= z >> 30; z *= 0xbf58476d1ce4e5b9;
//!            z ^= z >> 27; z *= 0x94d049bb133111eb; z ^= z >> 31   (wrapping u64)
//! key_o    = mix(mix(S) ^ (o + 1))
//! off_o,a  = mix(key_o ^ (a + 1)) >> 40       for axes a = 0, 1, 2 (x, y, z)
//! u_a      = index_a + off_o,a;  c_a = u_a / λ (integer);  t_a = (u_a mod λ) · (1/λ)
//! corner (c_x + dx, c_y + dy, c_z + dz), dx, dy, dz ∈ {0, 1}:
//!   h = mix(key_o ^ mix((c_x+dx) ^ mix((c_y+dy) ^ mix(c_z+dz)))),  g = GRAD[(h >> 32) mod 12]
//!   gx_{dx dy dz} = g_x;   q_{dx dy dz} = g_y · (t_y − dy) + g_z · (t_z − dz)
//! GRAD     = (1,1,0) (−1,1,0) (1,−1,0) (−1,−1,0) (1,0,1) (−1,0,1)
//!            (1,0,−1) (−1,0,−1) (0,1,1) (0,−1,1) (0,1,−1) (0,−1,−1)
//! w(t)     = ((t · t) · t) · (t · (t · 6 − 15) + 10)        (the quintic fade)
//! lerp(p, q, w) = p + w · (q − p)
//! yz(v, dx) = lerp(lerp(v_{dx 0 0}, v_{dx 1 0}, wy), lerp(v_{dx 0 1}, v_{dx 1 1}, wy), wz)
//! n_o      = lerp(yz(gx, 0) · t_x + yz(q, 0),  yz(gx, 1) · (t_x − 1) + yz(q, 1),  wx)
//! ```
//!
//! with `wx = w(t_x)`, `wy = w(t_y)`, `wz = w(t_z)`. That is Perlin's trilinear blend of the
//! corner values `g · (t − d)`, grouped so that a row along x blends `y` and `z` once per lattice plane.
//! Below 0 is the lower fluid (inside, as for every field: below the iso value is inside).

use super::{ScalarField, ScalarType};
use crate::volume::MAX_SAMPLES;
use crate::{Error, Grid, Result, Volume};
use rayon::prelude::*;

/// The prefix of every procedural field name.
pub const PREFIX: &str = "procedural:";

/// Finest wavelength of the noise, in samples.
pub const LAMBDA_MIN: u64 = 4;

/// Amplitude ratio of one octave to the next coarser one (Kolmogorov's `2^(−1/3)` ≈ 0.79,
/// rounded).
pub const GAIN: f64 = 0.8;

/// Weight of the noise against the ramp (the ramp goes from −4 to 4 over the depth, so the
/// two fluids mix over about the middle 60 % of it).
pub const AMPLITUDE: f64 = 3.0;

/// Width of the tank's wall term, in samples.
pub const WALL: u64 = 4;

/// The 12 gradients of improved noise (the midpoints of a cube's edges).
const GRAD: [[f64; 3]; 12] = [
    [1.0, 1.0, 0.0],
    [-1.0, 1.0, 0.0],
    [1.0, -1.0, 0.0],
    [-1.0, -1.0, 0.0],
    [1.0, 0.0, 1.0],
    [-1.0, 0.0, 1.0],
    [1.0, 0.0, -1.0],
    [-1.0, 0.0, -1.0],
    [0.0, 1.0, 1.0],
    [0.0, -1.0, 1.0],
    [0.0, 1.0, -1.0],
    [0.0, -1.0, -1.0],
];

/// splitmix64's finaliser: a bijective mix of 64 bits.
#[inline]
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The quintic fade `6t⁵ − 15t⁴ + 10t³`, in the module's order of operations.
#[inline]
fn fade(t: f64) -> f64 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

#[inline]
fn lerp(p: f64, q: f64, w: f64) -> f64 {
    p + w * (q - p)
}

/// One octave of noise: its wavelength, amplitude, hash key and lattice offsets.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Octave {
    /// `log2 λ`.
    shift: u32,
    /// `1 / λ` (exact: λ is a power of two).
    inv: f64,
    amp: f64,
    key: u64,
    off: [u64; 3],
}

impl Octave {
    /// Lattice cell and fraction of index `x` along axis `a`.
    #[inline]
    fn locate(&self, x: u64, a: usize) -> (u64, f64) {
        let u = x + self.off[a];
        let mask = (1u64 << self.shift) - 1;
        (u >> self.shift, (u & mask) as f64 * self.inv)
    }

    /// The hashes `mix(c_y ^ mix(c_z))` of the four lattice rows `(c_y + dy, c_z + dz)` around
    /// `(cy, cz)`, row `dy + 2·dz`: the same along a row of samples.
    #[inline]
    fn rows(cy: u64, cz: u64) -> [u64; 4] {
        [0, 1, 2, 3].map(|n| mix((cy + (n & 1)) ^ mix(cz + (n >> 1))))
    }

    /// The `y`, `z` blends `(G, Q)` of the corners' `g_x` and `g_y·(t_y − dy) + g_z·(t_z − dz)`
    /// on lattice plane `x` of lattice rows `rows` ([`Octave::rows`]), at fractions `ty`, `tz`
    /// (fades `wy`, `wz`): face `dx = 0` of cell `x`, and face `dx = 1` of cell `x − 1`.
    #[inline]
    fn face(&self, x: u64, rows: &[u64; 4], ty: f64, tz: f64, wy: f64, wz: f64) -> [f64; 2] {
        let mut gx = [0.0; 4];
        let mut q = [0.0; 4];
        for n in 0..4 {
            let (dy, dz) = (n & 1, n >> 1);
            let h = mix(self.key ^ mix(x ^ rows[n]));
            let g = &GRAD[((h >> 32) % 12) as usize];
            gx[n] = g[0];
            q[n] = g[1] * (ty - dy as f64) + g[2] * (tz - dz as f64);
        }
        let yz = |v: &[f64; 4]| lerp(lerp(v[0], v[1], wy), lerp(v[2], v[3], wy), wz);
        [yz(&gx), yz(&q)]
    }

    /// The noise at fraction `tx` of the cell between faces `f0` and `f1` ([`Octave::face`]).
    #[inline]
    fn eval(f0: &[f64; 2], f1: &[f64; 2], tx: f64) -> f64 {
        lerp(f0[0] * tx + f0[1], f1[0] * (tx - 1.0) + f1[1], fade(tx))
    }
}

/// The mixing-layer field of a `dims` grid with `seed` (module documentation: the formula).
#[derive(Clone, Debug, PartialEq)]
pub struct Mixing {
    dims: [usize; 3],
    seed: u64,
    octaves: Vec<Octave>,
    /// The ramp's `L` and the wall's `K`.
    layer: f64,
    wall: f64,
}

impl Mixing {
    /// The field of `dims` samples (each at least 1 and at most [`MAX_SAMPLES`]) with `seed`.
    pub fn new(dims: [usize; 3], seed: u64) -> Result<Mixing> {
        let name = name(dims, seed);
        check_dims(dims, &name)?;
        let d = dims[2];
        let layer = d as f64 / 8.0;
        let mut lambda = LAMBDA_MIN;
        while lambda * 2 <= (d / 4) as u64 {
            lambda *= 2;
        }
        let mut octaves = Vec::new();
        let (mut amp, mut sum) = (1.0, 0.0);
        let s = mix(seed);
        let mut o = 0u64;
        while lambda >= LAMBDA_MIN {
            let key = mix(s ^ (o + 1));
            octaves.push(Octave {
                shift: lambda.trailing_zeros(),
                inv: 1.0 / lambda as f64,
                amp,
                key,
                off: [0, 1, 2].map(|a| mix(key ^ (a + 1)) >> 40),
            });
            sum += amp;
            amp *= GAIN;
            lambda /= 2;
            o += 1;
        }
        let wall = (d - 1) as f64 / (2.0 * layer) + 2.0 * AMPLITUDE * sum + 1.0;
        Ok(Mixing {
            dims,
            seed,
            octaves,
            layer,
            wall,
        })
    }

    /// Samples along x, y and z.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// The seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The wavelengths of the octaves, coarsest first, in samples.
    pub fn wavelengths(&self) -> Vec<u64> {
        self.octaves.iter().map(|o| 1u64 << o.shift).collect()
    }

    /// The field's name, `procedural:mixing:WxHxD:seed=N` ([`parse`] reads it back).
    pub fn name(&self) -> String {
        name(self.dims, self.seed)
    }

    /// The ramp and wall terms of sample `(i, j, k)`: `ramp(k)` and `wall(i, j, k)`.
    #[inline]
    fn ramp_wall(&self, i: usize, j: usize, k: usize) -> (f64, f64) {
        let [w, h, d] = self.dims;
        let ramp = (k as f64 - (d - 1) as f64 / 2.0) / self.layer;
        let dist = i.min(w - 1 - i).min(j.min(h - 1 - j)).min(k.min(d - 1 - k)) as u64;
        let wall = if dist < WALL {
            self.wall * (1.0 - dist as f64 / WALL as f64)
        } else {
            0.0
        };
        (ramp, wall)
    }

    /// Sample `(i, j, k)` (each index below its dimension), computed alone.
    pub fn sample(&self, i: usize, j: usize, k: usize) -> f32 {
        debug_assert!(i < self.dims[0] && j < self.dims[1] && k < self.dims[2]);
        let mut s = 0.0;
        for o in &self.octaves {
            let (cx, tx) = o.locate(i as u64, 0);
            let (cy, ty) = o.locate(j as u64, 1);
            let (cz, tz) = o.locate(k as u64, 2);
            let (rows, wy, wz) = (Octave::rows(cy, cz), fade(ty), fade(tz));
            let f0 = o.face(cx, &rows, ty, tz, wy, wz);
            let f1 = o.face(cx + 1, &rows, ty, tz, wy, wz);
            s += o.amp * Octave::eval(&f0, &f1, tx);
        }
        let (ramp, wall) = self.ramp_wall(i, j, k);
        ((ramp + AMPLITUDE * s) + wall) as f32
    }

    /// Samples `x0 ..= x0 + out.len() − 1` of row `(j, k)` into `out`: the same values as
    /// [`Mixing::sample`], the corners of each lattice plane hashed once.
    fn row(&self, x0: usize, j: usize, k: usize, out: &mut [f32], s: &mut Vec<f64>) {
        s.clear();
        s.resize(out.len(), 0.0);
        for o in &self.octaves {
            let (cy, ty) = o.locate(j as u64, 1);
            let (cz, tz) = o.locate(k as u64, 2);
            let (wy, wz) = (fade(ty), fade(tz));
            let rows = Octave::rows(cy, cz);
            // The faces of the current cell; the next cell's first face is this one's second.
            let (first, _) = o.locate(x0 as u64, 0);
            let mut current = first;
            let mut f0 = o.face(first, &rows, ty, tz, wy, wz);
            let mut f1 = o.face(first + 1, &rows, ty, tz, wy, wz);
            for (n, acc) in s.iter_mut().enumerate() {
                let (cx, tx) = o.locate((x0 + n) as u64, 0);
                if cx != current {
                    f0 = f1;
                    f1 = o.face(cx + 1, &rows, ty, tz, wy, wz);
                    current = cx;
                }
                *acc += o.amp * Octave::eval(&f0, &f1, tx);
            }
        }
        for (n, (v, acc)) in out.iter_mut().zip(s.iter()).enumerate() {
            let (ramp, wall) = self.ramp_wall(x0 + n, j, k);
            *v = ((ramp + AMPLITUDE * acc) + wall) as f32;
        }
    }

    /// Fills `out` (x fastest, `size[0]·size[1]·size[2]` long) with the samples of the box of
    /// `size` samples from sample `lo`, in parallel; the values are [`Mixing::sample`]'s, so the
    /// threads and the box do not change them.
    pub fn fill_into(&self, lo: [usize; 3], size: [usize; 3], out: &mut [f32]) -> Result<()> {
        let n = self.check_box(lo, size)?;
        if out.len() != n {
            return Err(Error::invalid(format!(
                "{}: a box of {size:?} samples needs {n} values, the buffer has {}",
                self.name(),
                out.len()
            )));
        }
        out.par_chunks_mut(size[0])
            .enumerate()
            .for_each_init(Vec::new, |s, (r, row)| {
                let (j, k) = (lo[1] + r % size[1], lo[2] + r / size[1]);
                self.row(lo[0], j, k, row, s);
            });
        Ok(())
    }

    /// The box of `size` samples from sample `lo` as a volume on the field's own coordinates
    /// (origin `lo`, cell 1).
    pub fn fill(&self, lo: [usize; 3], size: [usize; 3]) -> Result<Volume<f32>> {
        let n = self.check_box(lo, size)?;
        super::check_memory(4 * n, &self.name())?;
        let mut data = crate::volume::filled(n, 0.0f32);
        self.fill_into(lo, size, &mut data)?;
        Ok(Volume {
            grid: Grid {
                origin: lo.map(|v| v as f64),
                h: 1.0,
                dims: size,
            },
            data,
        })
    }

    /// The whole grid as a [`ScalarField`] (spacing 1, origin 0): at most [`MAX_SAMPLES`].
    pub fn field(&self) -> Result<ScalarField> {
        let [w, h, d] = self.dims;
        let n = w as u128 * h as u128 * d as u128;
        if n > MAX_SAMPLES as u128 {
            return Err(Error::TooLarge(format!(
                "{}: the whole grid has {n} samples, more than {MAX_SAMPLES}; only boxes of it \
                 can be made (sdv field --box)",
                self.name()
            )));
        }
        let v = self.fill([0; 3], self.dims)?;
        Ok(ScalarField {
            dims: self.dims,
            spacing: [1.0; 3],
            origin: [0.0; 3],
            scalar: ScalarType::F32,
            data: v.data,
        })
    }

    /// The sample count of a box inside the grid, or an error naming what is wrong.
    fn check_box(&self, lo: [usize; 3], size: [usize; 3]) -> Result<usize> {
        let name = self.name();
        for a in 0..3 {
            let inside = size[a] >= 1
                && lo[a]
                    .checked_add(size[a])
                    .is_some_and(|e| e <= self.dims[a]);
            if !inside {
                return Err(Error::file(
                    &name,
                    None,
                    format!(
                        "box from {lo:?} of {size:?} samples is not inside the grid of {:?} \
                         samples (axis {})",
                        self.dims,
                        ["x", "y", "z"][a]
                    ),
                ));
            }
        }
        let n = size[0] as u128 * size[1] as u128 * size[2] as u128;
        if n > MAX_SAMPLES as u128 {
            return Err(Error::TooLarge(format!(
                "{name}: a box of {size:?} has {n} samples, more than {MAX_SAMPLES}; take a \
                 smaller box"
            )));
        }
        Ok(n as usize)
    }
}

/// `procedural:mixing:WxHxD:seed=N`.
fn name(dims: [usize; 3], seed: u64) -> String {
    let [w, h, d] = dims;
    format!("{PREFIX}mixing:{w}x{h}x{d}:seed={seed}")
}

/// Each axis at least 1 and at most [`MAX_SAMPLES`] (the library's limit along one axis).
fn check_dims(dims: [usize; 3], name: &str) -> Result<()> {
    for (a, &n) in dims.iter().enumerate() {
        let axis = ["x", "y", "z"][a];
        if n == 0 {
            return Err(Error::file(
                name,
                None,
                format!("dimension {axis} is 0: every axis needs at least 1 sample"),
            ));
        }
        if n > MAX_SAMPLES {
            return Err(Error::TooLarge(format!(
                "{name}: dimension {axis} is {n}, more than {MAX_SAMPLES} samples (the \
                 library's limit along one axis)"
            )));
        }
    }
    Ok(())
}

/// True when `text` names a procedural field (starts with [`PREFIX`]).
pub fn is_procedural(text: &str) -> bool {
    text.starts_with(PREFIX)
}

/// Parses `procedural:mixing:WxHxD[:seed=N]` (seed 0 when not given), with an error naming
/// what is wrong: the kind, the dimensions, a count that is 0 or too large, the seed, an
/// unknown option.
pub fn parse(text: &str) -> Result<Mixing> {
    const FORM: &str = "expected procedural:mixing:WxHxD[:seed=N]";
    let bad = |what: String| Error::file(text, None, format!("{what} ({FORM})"));
    let rest = text
        .strip_prefix(PREFIX)
        .ok_or_else(|| bad("not a procedural field name".into()))?;
    let mut parts = rest.split(':');
    let kind = parts.next().unwrap_or("");
    if kind != "mixing" {
        return Err(bad(if kind.is_empty() {
            "no kind of procedural field given".into()
        } else {
            format!("unknown kind of procedural field '{kind}' (known: mixing)")
        }));
    }
    let dims_text = parts
        .next()
        .ok_or_else(|| bad("no dimensions given".into()))?;
    let counts: Vec<&str> = dims_text.split(['x', 'X']).collect();
    if counts.len() != 3 {
        return Err(bad(format!(
            "dimensions '{dims_text}' are not three counts WxHxD"
        )));
    }
    let mut dims = [0usize; 3];
    for (a, c) in counts.iter().enumerate() {
        let axis = ["x", "y", "z"][a];
        if c.is_empty() || !c.bytes().all(|b| b.is_ascii_digit()) {
            return Err(bad(format!(
                "dimension {axis} '{c}' in '{dims_text}' is not a count"
            )));
        }
        // Digits only: a parse failure is an overflow.
        dims[a] = c.parse().map_err(|_| {
            Error::TooLarge(format!(
                "{text}: dimension {axis} is {c}, more than {MAX_SAMPLES} samples (the \
                 library's limit along one axis)"
            ))
        })?;
    }
    let mut seed = None;
    for opt in parts {
        let (key, value) = opt.split_once('=').unwrap_or((opt, ""));
        match key {
            "seed" if seed.is_some() => return Err(bad("seed given twice".into())),
            "seed" => {
                let ok = !value.is_empty() && value.bytes().all(|b| b.is_ascii_digit());
                seed = Some(value.parse::<u64>().ok().filter(|_| ok).ok_or_else(|| {
                    bad(format!(
                        "seed '{value}' is not a whole number from 0 to {}",
                        u64::MAX
                    ))
                })?);
            }
            "" => return Err(bad("empty option after ':'".into())),
            _ => return Err(bad(format!("unknown option '{opt}' (known: seed=N)"))),
        }
    }
    check_dims(dims, text)?;
    Mixing::new(dims, seed.unwrap_or(0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_is_the_samples_one_by_one() {
        let m = Mixing::new([40, 21, 64], 3).unwrap();
        assert_eq!(m.wavelengths(), vec![16, 8, 4]);
        let v = m.fill([5, 3, 10], [30, 4, 7]).unwrap();
        for k in 0..7 {
            for j in 0..4 {
                for i in 0..30 {
                    assert_eq!(
                        v.get(i, j, k).to_bits(),
                        m.sample(5 + i, 3 + j, 10 + k).to_bits()
                    );
                }
            }
        }
    }

    #[test]
    fn the_faces_are_outside_and_the_bottom_inside() {
        let m = Mixing::new([32, 32, 64], 0).unwrap();
        for a in 0..32 {
            for b in 0..32 {
                assert!(m.sample(a, b, 0) >= 1.0 && m.sample(a, b, 63) >= 1.0);
                assert!(m.sample(0, a, b) >= 1.0 && m.sample(31, a, 2 * b) >= 1.0);
            }
        }
        // Near the bottom (ramp −3.2) most is the lower fluid, near the top the upper;
        // the wall term is 0 from 4 samples in.
        let share = |k: usize, below: bool| {
            let n = (4..28)
                .flat_map(|j| (4..28).map(move |i| (i, j)))
                .filter(|&(i, j)| (m.sample(i, j, k) < 0.0) == below)
                .count();
            n as f64 / (24.0 * 24.0)
        };
        let (bottom, top) = (share(6, true), share(57, false));
        assert!(bottom > 0.75 && top > 0.75, "{bottom} {top}");
        assert!(share(31, true) > 0.2 && share(32, false) > 0.2);
    }

    #[test]
    fn names_parse_and_print() {
        let m = parse("procedural:mixing:64x32x16").unwrap();
        assert_eq!((m.dims(), m.seed()), ([64, 32, 16], 0));
        let m = parse("procedural:mixing:8X9x10:seed=18446744073709551615").unwrap();
        assert_eq!((m.dims(), m.seed()), ([8, 9, 10], u64::MAX));
        assert_eq!(parse(&m.name()).unwrap(), m);
    }
}

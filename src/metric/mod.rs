//! Metro-style surface error between two meshes (paper III.A).
//!
//! `d(X, Y)` of eq. (2) is the RMS, over the area of X, of the distance from a point of X to the
//! closest point of Y. It is estimated from area-uniform random samples of X ([`sample_surface`])
//! with exact closest points on Y from a [`Bvh`]. The symmetric error is the larger of the two
//! directions; all errors are relative to the bounding-box diagonal of the first mesh.

mod bvh;
mod sample;

pub use bvh::{Bvh, Closest};
pub use sample::sample_surface;

use std::fmt;

use rayon::prelude::*;

use crate::geometry::{widen, V3};
use crate::{Error, Mesh, Result};
use sample::{AreaTable, CHUNK};

/// Default samples per mesh: comparing two 200k-triangle spheres 1 % apart costs about 1.8 s of
/// CPU (about a second on two idle cores), and the RMS estimate's sampling spread is then about
/// 0.1 % for typical error distributions.
pub const DEFAULT_SAMPLES: usize = 500_000;

/// Distances below this fraction of the diagonal count as 0: they are the `f64` rounding of a
/// sample point and its closest point (far below the `f32` precision of mesh coordinates), so a
/// mesh compared with itself gives exactly 0.
pub const NOISE_FLOOR: f64 = 1e-12;

/// How [`compare`] samples the surfaces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CompareOptions {
    /// Area-uniform samples drawn on each mesh ([`DEFAULT_SAMPLES`] by default).
    pub samples: usize,
    /// Seed of the sample sequence; both meshes use it (see [`sample_surface`]).
    pub seed: u64,
}

impl Default for CompareOptions {
    fn default() -> Self {
        CompareOptions {
            samples: DEFAULT_SAMPLES,
            seed: 0,
        }
    }
}

/// The surface error between meshes A and B (paper III.A), every distance divided by
/// [`Comparison::diagonal`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Comparison {
    /// Bounding-box diagonal of A, in A's units.
    pub diagonal: f64,
    /// `d(A, B)` of eq. (2): RMS distance from samples of A to B.
    pub rms_ab: f64,
    /// `d(B, A)`.
    pub rms_ba: f64,
    /// Largest distance from a sample or vertex of A to B.
    pub max_ab: f64,
    /// Largest distance from a sample or vertex of B to A.
    pub max_ba: f64,
    /// The symmetric error: the larger of `rms_ab` and `rms_ba`.
    pub rms: f64,
    /// The symmetric maximum (Hausdorff estimate): the larger of `max_ab` and `max_ba`.
    pub max: f64,
    /// Peak signal-to-noise ratio in dB, `20 log10(1 / rms)`; infinite when `rms` is 0.
    pub psnr: f64,
    /// Samples drawn on each mesh.
    pub samples: usize,
}

/// Compares meshes `a` and `b` by the symmetric surface error of paper III.A.
///
/// Fails if either mesh has no triangles, a bad vertex index, a non-finite coordinate or no
/// area, or if `opts.samples` is 0. The result depends only on the inputs and `opts`, not on the
/// number of threads.
pub fn compare(a: &Mesh, b: &Mesh, opts: &CompareOptions) -> Result<Comparison> {
    if opts.samples == 0 {
        return Err(Error::invalid(
            "compare: the sample count must be at least 1",
        ));
    }
    let table_a = area_table(a, "A")?;
    let table_b = area_table(b, "B")?;
    let diagonal = a.diagonal();
    if !(diagonal > 0.0 && diagonal.is_finite()) {
        return Err(Error::invalid(format!(
            "compare: mesh A has a bounding-box diagonal of {diagonal}"
        )));
    }
    let (bvh_a, bvh_b) = rayon::join(|| Bvh::new(a), || Bvh::new(b));
    let (bvh_a, bvh_b) = (bvh_a?, bvh_b?);
    let n = opts.samples;
    let floor2 = (NOISE_FLOOR * diagonal).powi(2);
    let (ab, ba) = rayon::join(
        || directed(&table_a, a, &bvh_b, n, opts.seed, floor2),
        || directed(&table_b, b, &bvh_a, n, opts.seed, floor2),
    );
    let rms_ab = (ab.sum2 / n as f64).sqrt() / diagonal;
    let rms_ba = (ba.sum2 / n as f64).sqrt() / diagonal;
    let max_ab = ab.max2.sqrt() / diagonal;
    let max_ba = ba.max2.sqrt() / diagonal;
    let rms = rms_ab.max(rms_ba);
    let psnr = if rms > 0.0 {
        -20.0 * rms.log10()
    } else {
        f64::INFINITY
    };
    Ok(Comparison {
        diagonal,
        rms_ab,
        rms_ba,
        max_ab,
        max_ba,
        rms,
        max: max_ab.max(max_ba),
        psnr,
        samples: n,
    })
}

/// Checks `mesh` (named `name` in errors) and builds its area table.
fn area_table<'a>(mesh: &'a Mesh, name: &str) -> Result<AreaTable<'a>> {
    mesh.validate(&format!("compare: mesh {name}"))?;
    AreaTable::new(mesh).ok_or_else(|| {
        Error::invalid(format!(
            "compare: mesh {name} has zero (or non-finite) surface area"
        ))
    })
}

/// Sum and maximum of squared distances in one direction.
struct Directed {
    sum2: f64,
    max2: f64,
}

/// Squared distances from `n` samples of X (and, for the maximum only, X's vertices) to the
/// surface held by `to`, those below `floor2` counted as 0. Chunks are summed in order, so the
/// sum does not depend on threads.
fn directed(
    from: &AreaTable,
    from_mesh: &Mesh,
    to: &Bvh,
    n: usize,
    seed: u64,
    floor2: f64,
) -> Directed {
    let blocks = n.div_ceil(BLOCK);
    let per_block: Vec<(f64, f64)> = (0..blocks)
        .into_par_iter()
        .map(|i| {
            let len = BLOCK.min(n - i * BLOCK);
            let mut pts = vec![[0.0; 3]; len];
            for (k, c) in pts.chunks_mut(CHUNK).enumerate() {
                from.fill_chunk(seed, (i * (BLOCK / CHUNK) + k) as u64, c);
            }
            sort_spatially(&mut pts, to.bounds());
            sweep(&pts, to, floor2)
        })
        .collect();
    let mut sum2 = 0.0;
    let mut max2 = 0.0f64;
    for (s, m) in per_block {
        sum2 += s;
        max2 = max2.max(m);
    }
    let mut used = vec![false; from_mesh.positions.len()];
    for t in &from_mesh.triangles {
        for &v in t {
            used[v as usize] = true;
        }
    }
    let vmax = from_mesh
        .positions
        .par_chunks(BLOCK)
        .zip(used.par_chunks(BLOCK))
        .map(|(ps, us)| {
            let pts: Vec<V3> = ps
                .iter()
                .zip(us)
                .filter(|(_, &u)| u)
                .map(|(&p, _)| widen(p))
                .collect();
            sweep(&pts, to, floor2).1
        })
        .reduce(|| 0.0, f64::max);
    Directed {
        sum2,
        max2: max2.max(vmax),
    }
}

/// Sum and maximum of the squared distances from `pts`, taken in order, to `to` (those below
/// `floor2` as 0). Each query starts from the previous answer, which is near for sorted points.
fn sweep(pts: &[V3], to: &Bvh, floor2: f64) -> (f64, f64) {
    let mut sum = 0.0;
    let mut max = 0.0f64;
    let mut hint = 0;
    for &p in pts {
        let c = to.closest_from(p, hint);
        hint = c.triangle;
        let d2 = if c.dist2 < floor2 { 0.0 } else { c.dist2 };
        sum += d2;
        max = max.max(d2);
    }
    (sum, max)
}

/// Samples per parallel work item (a whole number of sample chunks).
const BLOCK: usize = 16 * CHUNK;

/// Sorts `pts` along a Morton (Z-order) curve over the box `(lo, hi)` so that consecutive
/// queries visit the same parts of the hierarchy.
fn sort_spatially(pts: &mut [V3], (lo, hi): (V3, V3)) {
    let scale = [0, 1, 2].map(|a| {
        let e = hi[a] - lo[a];
        if e > 0.0 {
            1023.0 / e
        } else {
            0.0
        }
    });
    let code = |p: &V3| -> u32 {
        let mut c = 0u32;
        for a in 0..3 {
            let q = ((p[a] - lo[a]) * scale[a]).clamp(0.0, 1023.0) as u32;
            for bit in 0..10 {
                c |= ((q >> bit) & 1) << (3 * bit + a as u32);
            }
        }
        c
    };
    pts.sort_by_cached_key(code);
}

impl Comparison {
    /// The comparison as a JSON object with the field names of this struct; an infinite `psnr`
    /// is written as `null`.
    pub fn to_json(&self) -> String {
        let psnr = if self.psnr.is_finite() {
            serde_json::json!(self.psnr)
        } else {
            serde_json::Value::Null
        };
        serde_json::json!({
            "diagonal": self.diagonal,
            "samples": self.samples,
            "rms_ab": self.rms_ab,
            "rms_ba": self.rms_ba,
            "max_ab": self.max_ab,
            "max_ba": self.max_ba,
            "rms": self.rms,
            "max": self.max,
            "psnr": psnr,
        })
        .to_string()
    }
}

impl fmt::Display for Comparison {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "surface error relative to the bbox diagonal of A ({:.6}), {} samples per mesh",
            self.diagonal, self.samples
        )?;
        writeln!(f, "              RMS          max")?;
        writeln!(
            f,
            "  A -> B     {:<11.4e}  {:.4e}",
            self.rms_ab, self.max_ab
        )?;
        writeln!(
            f,
            "  B -> A     {:<11.4e}  {:.4e}",
            self.rms_ba, self.max_ba
        )?;
        writeln!(f, "  symmetric  {:<11.4e}  {:.4e}", self.rms, self.max)?;
        write!(f, "  PSNR       {:.2} dB", self.psnr)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::geometry::{norm, normalize};

    /// The splitmix64 generator again, for test points.
    pub(crate) struct Rng(pub u64);

    impl Rng {
        pub(crate) fn f64(&mut self) -> f64 {
            let mut g = sample::SplitMix64(self.0);
            let x = g.next_f64();
            self.0 = g.0;
            x
        }
    }

    /// A geodesic sphere: each icosahedron face cut into `freq²` triangles, vertices pushed to
    /// the sphere of `radius` (faces do not share vertices). `20 freq²` triangles.
    pub(crate) fn icosphere(freq: u32, radius: f64) -> Mesh {
        let t = (1.0 + 5f64.sqrt()) / 2.0;
        let v: [V3; 12] = [
            [-1.0, t, 0.0],
            [1.0, t, 0.0],
            [-1.0, -t, 0.0],
            [1.0, -t, 0.0],
            [0.0, -1.0, t],
            [0.0, 1.0, t],
            [0.0, -1.0, -t],
            [0.0, 1.0, -t],
            [t, 0.0, -1.0],
            [t, 0.0, 1.0],
            [-t, 0.0, -1.0],
            [-t, 0.0, 1.0],
        ];
        let faces: [[usize; 3]; 20] = [
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ];
        let n = freq as usize;
        let mut mesh = Mesh::default();
        for f in faces {
            let [a, b, c] = f.map(|i| v[i]);
            let base = mesh.positions.len() as u32;
            // Row i has n + 1 - i points: a + (j/n)(b - a) + (i/n)(c - a).
            let mut row_start = Vec::new();
            for i in 0..=n {
                row_start.push(mesh.positions.len() as u32 - base);
                for j in 0..=(n - i) {
                    let (s, r) = (j as f64 / n as f64, i as f64 / n as f64);
                    let p = [0, 1, 2].map(|k| a[k] + s * (b[k] - a[k]) + r * (c[k] - a[k]));
                    let p = normalize(p);
                    mesh.positions.push(p.map(|x| (x * radius) as f32));
                }
            }
            for i in 0..n {
                for j in 0..(n - i) {
                    let p = base + row_start[i] + j as u32;
                    let q = base + row_start[i + 1] + j as u32;
                    mesh.triangles.push([p, p + 1, q]);
                    if j + 1 < n - i {
                        mesh.triangles.push([p + 1, q + 1, q]);
                    }
                }
            }
        }
        mesh
    }

    /// A torus around z with `major × minor` quads split into triangles.
    pub(crate) fn torus(major: u32, minor: u32, big_r: f64, small_r: f64) -> Mesh {
        let mut mesh = Mesh::default();
        let tau = std::f64::consts::TAU;
        for i in 0..major {
            for j in 0..minor {
                let (u, v) = (tau * i as f64 / major as f64, tau * j as f64 / minor as f64);
                let r = big_r + small_r * v.cos();
                mesh.positions
                    .push([r * u.cos(), r * u.sin(), small_r * v.sin()].map(|x| x as f32));
            }
        }
        let id = |i: u32, j: u32| (i % major) * minor + (j % minor);
        for i in 0..major {
            for j in 0..minor {
                let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
                mesh.triangles.push([a, b, c]);
                mesh.triangles.push([a, c, d]);
            }
        }
        mesh
    }

    /// A closed rod 100 long and 0.1 wide of sliver triangles: 6 sides, 4 segments.
    pub(crate) fn long_thin() -> Mesh {
        let mut mesh = Mesh::default();
        let (sides, segs) = (6u32, 4u32);
        for s in 0..=segs {
            for k in 0..sides {
                let a = std::f64::consts::TAU * k as f64 / sides as f64;
                let x = 100.0 * s as f64 / segs as f64 - 50.0;
                mesh.positions
                    .push([x, 0.05 * a.cos(), 0.05 * a.sin()].map(|x| x as f32));
            }
        }
        let id = |s: u32, k: u32| s * sides + k % sides;
        for s in 0..segs {
            for k in 0..sides {
                mesh.triangles
                    .push([id(s, k), id(s + 1, k), id(s + 1, k + 1)]);
                mesh.triangles
                    .push([id(s, k), id(s + 1, k + 1), id(s, k + 1)]);
            }
        }
        for k in 1..sides - 1 {
            mesh.triangles.push([id(0, 0), id(0, k + 1), id(0, k)]);
            mesh.triangles
                .push([id(segs, 0), id(segs, k), id(segs, k + 1)]);
        }
        // The faces above wind inwards; turn them outwards.
        mesh.triangles.iter_mut().for_each(|t| t.swap(1, 2));
        mesh
    }

    fn scaled(mesh: &Mesh, s: f32) -> Mesh {
        Mesh {
            positions: mesh.positions.iter().map(|p| p.map(|x| x * s)).collect(),
            triangles: mesh.triangles.clone(),
        }
    }

    #[test]
    fn test_meshes_are_closed_and_sized() {
        let s = icosphere(32, 1.0);
        assert_eq!(s.triangles.len(), 20 * 32 * 32);
        assert!((s.area() - 4.0 * std::f64::consts::PI).abs() < 0.01);
        assert!((s.signed_volume() - 4.0 / 3.0 * std::f64::consts::PI).abs() < 0.01);
        let t = torus(64, 32, 1.0, 0.3);
        assert!(t.signed_volume() > 0.0);
        assert!(long_thin().signed_volume() > 0.0);
    }

    #[test]
    fn a_mesh_against_itself_is_exactly_zero() {
        let m = torus(40, 20, 1.0, 0.3);
        let opts = CompareOptions {
            samples: 20_000,
            seed: 5,
        };
        let c = compare(&m, &m, &opts).unwrap();
        assert_eq!(c.rms, 0.0);
        assert_eq!(c.max, 0.0);
        assert_eq!(
            (c.rms_ab, c.rms_ba, c.max_ab, c.max_ba),
            (0.0, 0.0, 0.0, 0.0)
        );
        assert_eq!(c.psnr, f64::INFINITY);
        assert_eq!(c.samples, 20_000);
        assert!(c.to_json().contains("\"psnr\":null"));
    }

    #[test]
    fn scaled_sphere_is_one_percent_of_the_radius() {
        let a = icosphere(32, 1.0);
        let b = scaled(&a, 1.01);
        let opts = CompareOptions {
            samples: 100_000,
            seed: 9,
        };
        let c = compare(&a, &b, &opts).unwrap();
        assert!((c.diagonal - a.diagonal()).abs() == 0.0);
        // For a sample x on A, 1.01 x lies on B, so the distance is close to 0.01 |x|; the
        // closest point is along the face normal, shorter only by the faces' tilt to x.
        let expect = |m: &Mesh, k: f64| {
            let pts = sample_surface(m, opts.samples, opts.seed);
            let mean2 = pts.iter().map(|p| norm(*p).powi(2)).sum::<f64>() / pts.len() as f64;
            k * mean2.sqrt() / c.diagonal
        };
        let e_ab = expect(&a, 0.01);
        let e_ba = expect(&b, 0.01 / 1.01);
        for (got, want) in [(c.rms_ab, e_ab), (c.rms_ba, e_ba)] {
            assert!(got <= want * (1.0 + 1e-4), "{got} vs {want}");
            assert!(got >= want * 0.99, "{got} vs {want}");
        }
        // And the symmetric error is 0.01 of the radius within a few percent.
        let want = 0.01 / c.diagonal;
        assert!((c.rms - want).abs() < 0.03 * want, "{} vs {want}", c.rms);
        assert!(c.max >= c.rms && c.max < 1.05 * want);
        assert!((c.psnr - (-20.0 * c.rms.log10())).abs() < 1e-9);
    }

    #[test]
    fn results_do_not_depend_on_threads() {
        let a = torus(40, 20, 1.0, 0.3);
        let b = torus(33, 17, 1.02, 0.28);
        let opts = CompareOptions {
            samples: 30_000,
            seed: 1,
        };
        let many = compare(&a, &b, &opts).unwrap();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let one = pool.install(|| compare(&a, &b, &opts)).unwrap();
        assert_eq!(many, one);
        assert!(many.rms > 0.0 && many.psnr.is_finite());
        assert_eq!(many.rms, many.rms_ab.max(many.rms_ba));
    }

    #[test]
    fn reports_are_readable() {
        let a = icosphere(4, 1.0);
        let c = compare(
            &a,
            &scaled(&a, 1.1),
            &CompareOptions {
                samples: 1000,
                seed: 0,
            },
        )
        .unwrap();
        let v: serde_json::Value = serde_json::from_str(&c.to_json()).unwrap();
        assert_eq!(v["rms"].as_f64(), Some(c.rms));
        assert_eq!(v["samples"].as_u64(), Some(1000));
        assert_eq!(v["psnr"].as_f64(), Some(c.psnr));
        let text = c.to_string();
        assert!(text.contains("A -> B") && text.contains("symmetric") && text.contains(" dB"));
    }

    #[test]
    fn bad_inputs_are_errors() {
        let good = icosphere(2, 1.0);
        let opts = CompareOptions::default();
        let empty = Mesh::default();
        let no_tris = Mesh {
            positions: good.positions.clone(),
            triangles: vec![],
        };
        let mut nan = good.clone();
        nan.positions[3][1] = f32::NAN;
        let mut inf = good.clone();
        inf.positions[0][0] = f32::INFINITY;
        let flat = Mesh {
            positions: vec![[1.0, 1.0, 1.0]; 3],
            triangles: vec![[0, 1, 2]],
        };
        let line = Mesh {
            positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]],
            triangles: vec![[0, 1, 2]],
        };
        let bad_index = Mesh {
            positions: vec![[0.0; 3]; 3],
            triangles: vec![[0, 1, 3]],
        };
        for bad in [&empty, &no_tris, &nan, &inf, &flat, &line, &bad_index] {
            let e1 = compare(bad, &good, &opts).unwrap_err().to_string();
            let e2 = compare(&good, bad, &opts).unwrap_err().to_string();
            assert!(e1.contains("mesh A"), "{e1}");
            assert!(e2.contains("mesh B"), "{e2}");
        }
        let zero = CompareOptions {
            samples: 0,
            seed: 0,
        };
        assert!(compare(&good, &good, &zero).is_err());
    }

    /// Not a check: prints the time of the default comparison of two 200k-triangle spheres.
    /// Run with `cargo test --release --lib metric::tests::time_default -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn time_default_compare_200k() {
        let a = icosphere(100, 1.0);
        let b = scaled(&a, 1.01);
        assert_eq!(a.triangles.len(), 200_000);
        let t = std::time::Instant::now();
        let c = compare(&a, &b, &CompareOptions::default()).unwrap();
        let dt = t.elapsed();
        println!(
            "{c}\n{} threads, {:.3} s",
            rayon::current_num_threads(),
            dt.as_secs_f64()
        );
        assert!((c.rms * c.diagonal - 0.01).abs() < 3e-4);
    }
}

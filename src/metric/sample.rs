//! Area-uniform random points on a mesh: the Monte Carlo estimate of the integral in
//! eq. (2) of paper III.A.
//!
//! Points come in fixed-size chunks, each from its own generator seeded by `(seed, chunk)`, so the
//! points are the same whatever the number of threads. A triangle is picked by binary search in
//! the cumulative areas, then a point uniformly inside it from two uniform numbers (folded back
//! into the triangle when they land in the other half of the parallelogram).

use rayon::prelude::*;

use crate::geometry::{add, norm, scale, sub, triangle_normal, widen, V3};
use crate::Mesh;

/// Points per generator chunk; part of the definition of the sample sequence.
pub(crate) const CHUNK: usize = 4096;

/// The splitmix64 generator (Steele, Lea and Flood 2014).
#[derive(Clone, Debug)]
pub(crate) struct SplitMix64(pub(crate) u64);

impl SplitMix64 {
    /// A generator for chunk `chunk` of the stream `seed`.
    pub(crate) fn for_chunk(seed: u64, chunk: u64) -> Self {
        let mut g = SplitMix64(seed);
        let s = g.next_u64();
        SplitMix64(s ^ chunk.wrapping_mul(0xD1B5_4A32_D192_ED03))
    }

    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)` with 53 random bits.
    pub(crate) fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// A mesh's triangles with their cumulative areas, ready to draw points from.
pub(crate) struct AreaTable<'a> {
    mesh: &'a Mesh,
    /// `cumulative[i]`: total area of triangles `0..=i`.
    cumulative: Vec<f64>,
}

impl<'a> AreaTable<'a> {
    /// The table for `mesh`; `None` if the mesh fails [`Mesh::validate`] or has no area.
    pub(crate) fn new(mesh: &'a Mesh) -> Option<Self> {
        mesh.validate("mesh").ok()?;
        let mut total = 0.0;
        let cumulative: Vec<f64> = mesh
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|v| widen(mesh.positions[v as usize]));
                total += 0.5 * norm(triangle_normal(a, b, c));
                total
            })
            .collect();
        (total > 0.0 && total.is_finite()).then_some(AreaTable { mesh, cumulative })
    }

    /// Total surface area.
    pub(crate) fn total(&self) -> f64 {
        self.cumulative.last().copied().unwrap_or(0.0)
    }

    /// Fills `out` (at most [`CHUNK`] points) with chunk `chunk` of the stream `seed`.
    pub(crate) fn fill_chunk(&self, seed: u64, chunk: u64, out: &mut [V3]) {
        let mut rng = SplitMix64::for_chunk(seed, chunk);
        let total = self.total();
        let last = self.cumulative.len() - 1;
        for p in out.iter_mut() {
            let x = rng.next_f64() * total;
            // First triangle whose cumulative area exceeds x: never one of zero area.
            let i = self.cumulative.partition_point(|&c| c <= x).min(last);
            let [a, b, c] = self.mesh.triangles[i].map(|v| widen(self.mesh.positions[v as usize]));
            let mut u = rng.next_f64();
            let mut v = rng.next_f64();
            if u + v > 1.0 {
                u = 1.0 - u;
                v = 1.0 - v;
            }
            *p = add(a, add(scale(sub(b, a), u), scale(sub(c, a), v)));
        }
    }
}

/// `n` points distributed uniformly by area over `mesh`, the same for the same `seed` whatever
/// the number of threads. Empty if the mesh is invalid (see [`Mesh::validate`]) or has no area.
pub fn sample_surface(mesh: &Mesh, n: usize, seed: u64) -> Vec<[f64; 3]> {
    let Some(table) = AreaTable::new(mesh) else {
        return Vec::new();
    };
    let mut out = vec![[0.0; 3]; n];
    out.par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(i, c)| table.fill_chunk(seed, i as u64, c));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two disjoint triangles of areas 0.5 and 1.5, the second at x >= 10.
    fn two_triangles() -> Mesh {
        Mesh {
            positions: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [10.0, 0.0, 0.0],
                [13.0, 0.0, 0.0],
                [10.0, 0.0, 1.0],
            ],
            triangles: vec![[0, 1, 2], [3, 4, 5]],
        }
    }

    #[test]
    fn same_seed_same_points() {
        let m = two_triangles();
        let a = sample_surface(&m, 10_000, 7);
        let b = sample_surface(&m, 10_000, 7);
        let c = sample_surface(&m, 10_000, 8);
        assert_eq!(a.len(), 10_000);
        assert_eq!(a, b);
        assert_ne!(a, c);
        // A shorter request is a prefix of a longer one.
        assert_eq!(sample_surface(&m, 5000, 7)[..], a[..5000]);
    }

    #[test]
    fn same_points_on_any_thread_count() {
        let m = two_triangles();
        let many = sample_surface(&m, 20_000, 3);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let one = pool.install(|| sample_surface(&m, 20_000, 3));
        assert_eq!(many, one);
    }

    #[test]
    fn samples_are_uniform_by_area() {
        let m = two_triangles();
        let n = 100_000;
        let pts = sample_surface(&m, n, 11);
        let on_big: Vec<&V3> = pts.iter().filter(|p| p[0] >= 10.0).collect();
        let frac_big = on_big.len() as f64 / n as f64;
        // Expected 0.75; the standard deviation is 0.0014.
        assert!((frac_big - 0.75).abs() < 0.01, "{frac_big}");
        // Every point lies on its triangle.
        for p in &pts {
            if p[0] >= 10.0 {
                assert!(p[1] == 0.0 && p[2] >= 0.0 && (p[0] - 10.0) / 3.0 + p[2] <= 1.0 + 1e-12);
            } else {
                assert!(p[2] == 0.0 && p[0] >= 0.0 && p[1] >= 0.0 && p[0] + p[1] <= 1.0 + 1e-12);
            }
        }
        // Within the small triangle, the corner region u + v < 1/2 holds a quarter of the area.
        let small: Vec<&V3> = pts.iter().filter(|p| p[0] < 10.0).collect();
        let corner = small.iter().filter(|p| p[0] + p[1] < 0.5).count();
        let frac = corner as f64 / small.len() as f64;
        assert!((frac - 0.25).abs() < 0.015, "{frac}");
        // And the half x < 1/2 of the big one (in its own u) holds 3/4 of its area.
        let left = on_big.iter().filter(|p| p[0] < 11.5).count();
        let frac = left as f64 / on_big.len() as f64;
        assert!((frac - 0.75).abs() < 0.01, "{frac}");
    }

    #[test]
    fn zero_area_triangles_get_no_samples() {
        let mut m = two_triangles();
        m.positions.push([5.0, 5.0, 5.0]);
        m.triangles.insert(1, [6, 6, 6]);
        let pts = sample_surface(&m, 10_000, 1);
        assert!(pts.iter().all(|p| p[0] != 5.0));
    }

    #[test]
    fn bad_meshes_give_no_samples() {
        assert!(sample_surface(&Mesh::default(), 10, 1).is_empty());
        let flat = Mesh {
            positions: vec![[0.0; 3]; 3],
            triangles: vec![[0, 1, 2]],
        };
        assert!(sample_surface(&flat, 10, 1).is_empty());
    }
}

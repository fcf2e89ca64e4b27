//! The procedural mixing field (src/field/procedural.rs): its samples follow the documented
//! formula bit for bit, a box alone equals the whole grid there whatever the threads, its
//! isosurface is closed with many components and handles, and the CLI accepts its name where a
//! field file goes (`sdv field`, `sdv isosurface`, `sdv encode --iso`), refusing bad names.

use libsdv::field::procedural::{self, Mixing};
use libsdv::surface::topology;

/// The module documentation's formula, written again from the text alone (per corner, by
/// `dx, dy, dz`), to check the library against.
mod reference {
    fn mix(mut z: u64) -> u64 {
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
        z ^ (z >> 31)
    }
    const GRAD: [[f64; 3]; 12] = [
        [1., 1., 0.],
        [-1., 1., 0.],
        [1., -1., 0.],
        [-1., -1., 0.],
        [1., 0., 1.],
        [-1., 0., 1.],
        [1., 0., -1.],
        [-1., 0., -1.],
        [0., 1., 1.],
        [0., -1., 1.],
        [0., 1., -1.],
        [0., -1., -1.],
    ];
    fn w(t: f64) -> f64 {
        ((t * t) * t) * (t * (t * 6.0 - 15.0) + 10.0)
    }
    fn lerp(p: f64, q: f64, w: f64) -> f64 {
        p + w * (q - p)
    }

    pub fn sample(dims: [usize; 3], seed: u64, idx: [usize; 3]) -> f32 {
        let (a_noise, g_gain, m_wall) = (3.0, 0.8, 4usize);
        let d = dims[2];
        let l = d as f64 / 8.0;
        let mut lambdas = vec![4u64];
        while lambdas[0] * 2 <= d as u64 / 4 {
            lambdas.insert(0, lambdas[0] * 2);
        }
        let (mut s, mut a, mut sum_a) = (0.0, 1.0, 0.0);
        for (o, &lambda) in lambdas.iter().enumerate() {
            let key = mix(mix(seed) ^ (o as u64 + 1));
            let mut c = [0u64; 3];
            let mut t = [0.0; 3];
            for ax in 0..3 {
                let u = idx[ax] as u64 + (mix(key ^ (ax as u64 + 1)) >> 40);
                c[ax] = u / lambda;
                t[ax] = (u % lambda) as f64 * (1.0 / lambda as f64);
            }
            let mut gx = [[[0.0; 2]; 2]; 2];
            let mut q = [[[0.0; 2]; 2]; 2];
            for dx in 0..2 {
                for dy in 0..2 {
                    for dz in 0..2 {
                        let h = mix(key ^ mix((c[0] + dx) ^ mix((c[1] + dy) ^ mix(c[2] + dz))));
                        let g = GRAD[((h >> 32) % 12) as usize];
                        let (x, y, z) = (dx as usize, dy as usize, dz as usize);
                        gx[x][y][z] = g[0];
                        q[x][y][z] = g[1] * (t[1] - dy as f64) + g[2] * (t[2] - dz as f64);
                    }
                }
            }
            let (wx, wy, wz) = (w(t[0]), w(t[1]), w(t[2]));
            let yz = |v: &[[[f64; 2]; 2]; 2], x: usize| {
                lerp(
                    lerp(v[x][0][0], v[x][1][0], wy),
                    lerp(v[x][0][1], v[x][1][1], wy),
                    wz,
                )
            };
            let n = lerp(
                yz(&gx, 0) * t[0] + yz(&q, 0),
                yz(&gx, 1) * (t[0] - 1.0) + yz(&q, 1),
                wx,
            );
            s += a * n;
            sum_a += a;
            a *= g_gain;
        }
        let ramp = (idx[2] as f64 - (d - 1) as f64 / 2.0) / l;
        let k_wall = (d - 1) as f64 / (2.0 * l) + 2.0 * a_noise * sum_a + 1.0;
        let dist = (0..3)
            .map(|ax| idx[ax].min(dims[ax] - 1 - idx[ax]))
            .min()
            .unwrap();
        let wall = if dist < m_wall {
            k_wall * (1.0 - dist as f64 / m_wall as f64)
        } else {
            0.0
        };
        ((ramp + a_noise * s) + wall) as f32
    }
}

#[test]
fn samples_follow_the_documented_formula() {
    for (dims, seed) in [
        ([37, 20, 70], 0u64),
        ([16, 16, 16], 5),
        ([9, 300, 140], u64::MAX),
    ] {
        let m = Mixing::new(dims, seed).unwrap();
        let mut checked = 0;
        for k in (0..dims[2]).step_by(3) {
            for j in (0..dims[1]).step_by(7) {
                for i in 0..dims[0] {
                    let want = reference::sample(dims, seed, [i, j, k]);
                    assert_eq!(m.sample(i, j, k).to_bits(), want.to_bits(), "{i} {j} {k}");
                    checked += 1;
                }
            }
        }
        assert!(checked >= 288, "{checked}");
    }
}

#[test]
fn a_box_alone_equals_the_whole_grid_whatever_the_threads() {
    let m = procedural::parse("procedural:mixing:48x40x56:seed=9").unwrap();
    let whole = m.field().unwrap();
    assert_eq!(whole.dims, [48, 40, 56]);
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    };
    let (lo, size) = ([7, 3, 20], [30, 37, 11]);
    let one = pool(1).install(|| m.fill(lo, size).unwrap());
    let three = pool(3).install(|| m.fill(lo, size).unwrap());
    assert_eq!(one.grid.origin, [7.0, 3.0, 20.0]);
    assert_eq!((one.grid.h, one.grid.dims), (1.0, size));
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&one.data), bits(&three.data));
    for k in 0..size[2] {
        for j in 0..size[1] {
            for i in 0..size[0] {
                let (x, y, z) = (lo[0] + i, lo[1] + j, lo[2] + k);
                let v = one.get(i, j, k);
                assert_eq!(v.to_bits(), whole.get(x, y, z).to_bits());
                assert_eq!(v.to_bits(), m.sample(x, y, z).to_bits());
            }
        }
    }
    // The whole grid made in 1 and in 3 threads.
    let again = pool(1).install(|| m.field().unwrap());
    assert_eq!(bits(&again.data), bits(&whole.data));
    // Another seed is another field.
    let other = Mixing::new([48, 40, 56], 10).unwrap().field().unwrap();
    let same = whole
        .data
        .iter()
        .zip(&other.data)
        .filter(|(a, b)| a == b)
        .count();
    assert!(same < whole.data.len() / 10, "{same}");
}

#[test]
fn the_isosurface_is_closed_with_many_components_and_handles() {
    // A flat interface in the tank would be 1 component of genus 0.
    for seed in [0, 1] {
        let m = Mixing::new([64, 64, 64], seed).unwrap();
        let f = m.field().unwrap();
        let (lo, hi) = f.range().unwrap();
        assert!(lo < -2.0 && hi > 2.0, "{lo} {hi}");
        let s = f.isosurface(0.0).unwrap();
        let t = topology(&s);
        assert!(t.is_watertight(), "{t:?}");
        let genus = t.genus.expect("a closed surface has a genus");
        assert!(t.components >= 20 && genus >= 20, "seed {seed}: {t:?}");
        // The surface stays inside the tank's walls, and reaches across the mixing layer.
        let (a, b) = s.bounds().unwrap();
        assert!(a.iter().all(|&c| c > 0.0) && b.iter().all(|&c| c < 63.0));
        assert!(b[0] - a[0] > 50.0 && b[1] - a[1] > 50.0);
    }
}

#[test]
fn bad_names_and_boxes_say_what_is_wrong() {
    let err = |name: &str| procedural::parse(name).unwrap_err().to_string();
    for (name, says) in [
        (
            "procedural:mixing:64x64",
            "dimensions '64x64' are not three counts",
        ),
        ("procedural:mixing:64x64x64x2", "are not three counts"),
        ("procedural:mixing:0x4x4", "dimension x is 0"),
        ("procedural:mixing:4x-4x4", "dimension y '-4'"),
        ("procedural:mixing:4x4x", "dimension z ''"),
        (
            "procedural:mixing:4x4x3000000000",
            "dimension z is 3000000000, more than",
        ),
        (
            "procedural:mixing:4x4x99999999999999999999999",
            "dimension z is 9999",
        ),
        (
            "procedural:foo:4x4x4",
            "unknown kind of procedural field 'foo'",
        ),
        ("procedural:", "no kind"),
        ("procedural:mixing", "no dimensions"),
        (
            "procedural:mixing:4x4x4:seed=-1",
            "seed '-1' is not a whole number",
        ),
        ("procedural:mixing:4x4x4:seed=", "seed '' is not"),
        (
            "procedural:mixing:4x4x4:seed=18446744073709551616",
            "seed '18446744073709551616'",
        ),
        ("procedural:mixing:4x4x4:seed=1:seed=2", "seed given twice"),
        ("procedural:mixing:4x4x4:size=2", "unknown option 'size=2'"),
        ("procedural:mixing:4x4x4:", "empty option"),
    ] {
        let e = err(name);
        assert!(e.contains(name) && e.contains(says), "{name}: {e}");
    }
    assert_eq!(
        procedural::parse("procedural:mixing:4x4x3000000000")
            .unwrap_err()
            .class(),
        libsdv::Class::TooLarge
    );
    // A grid too large to be made whole is still a field, made box by box.
    let big = procedural::parse("procedural:mixing:2048x2048x1920").unwrap();
    let e = big.field().unwrap_err().to_string();
    assert!(
        e.contains("8053063680 samples") && e.contains("--box"),
        "{e}"
    );
    let v = big.fill([1000, 1000, 950], [4, 3, 2]).unwrap();
    assert_eq!(v.data[5], big.sample(1001, 1001, 950));
    let e = big.fill([2046, 0, 0], [3, 1, 1]).unwrap_err().to_string();
    assert!(
        e.contains("not inside the grid") && e.contains("axis x"),
        "{e}"
    );
    let e = big
        .fill([0, 0, 0], [2048, 2048, 600])
        .unwrap_err()
        .to_string();
    assert!(e.contains("more than"), "{e}");
    let mut short = vec![0.0; 5];
    assert!(big.fill_into([0; 3], [2, 2, 2], &mut short).is_err());
}

#[cfg(feature = "cli")]
mod cli {
    use super::*;
    use std::path::{Path, PathBuf};
    use std::process::Command;

    fn sdv(args: &[&str]) -> (bool, String, String) {
        let out = Command::new(env!("CARGO_BIN_EXE_sdv"))
            .args(args)
            .output()
            .unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    }

    fn tmp(test: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("libsdv-procedural-{}-{test}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn s(p: &Path) -> &str {
        p.to_str().unwrap()
    }

    #[test]
    fn sdv_field_writes_a_box_that_reads_back_as_the_samples() {
        let dir = tmp("field");
        let out = dir.join("w.nrrd");
        let name = "procedural:mixing:40x36x50:seed=4";
        let (ok, stdout, stderr) = sdv(&["field", name, "--box", "3,5,7,22,20,31", "-o", s(&out)]);
        assert!(ok, "{stderr}");
        assert!(stdout.contains("20 x 16 x 25 samples"), "{stdout}");
        let f = libsdv::field::read(&out).unwrap();
        assert_eq!(
            (f.dims, f.spacing, f.origin),
            ([20, 16, 25], [1.0; 3], [3.0, 5.0, 7.0])
        );
        let m = procedural::parse(name).unwrap();
        for k in 0..25 {
            for j in 0..16 {
                for i in 0..20 {
                    assert_eq!(
                        f.get(i, j, k).to_bits(),
                        m.sample(3 + i, 5 + j, 7 + k).to_bits()
                    );
                }
            }
        }
        // No box: the whole grid; a file field's box is cut from its samples.
        let all = dir.join("all.nrrd");
        assert!(sdv(&["field", name, "-o", s(&all)]).0);
        let whole = libsdv::field::read(&all).unwrap();
        assert_eq!(whole.data, m.field().unwrap().data);
        let cut = dir.join("cut.nrrd");
        let (ok, _, stderr) = sdv(&["field", s(&all), "--box", "3,5,7,22,20,31", "-o", s(&cut)]);
        assert!(ok, "{stderr}");
        assert_eq!(libsdv::field::read(&cut).unwrap(), f);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_name_goes_where_a_field_file_goes_and_bad_ones_are_refused() {
        let dir = tmp("forms");
        let name = "procedural:mixing:24x24x24:seed=2";
        let ply = dir.join("s.ply");
        let (ok, stdout, stderr) = sdv(&["isosurface", name, "--iso", "0", "-o", s(&ply)]);
        assert!(ok, "{stderr}");
        let want = procedural::parse(name)
            .unwrap()
            .field()
            .unwrap()
            .isosurface(0.0)
            .unwrap();
        assert!(
            stdout.contains(&format!("{} triangles", want.triangles.len())),
            "{stdout}"
        );
        let sdvf = dir.join("s.sdv");
        let (ok, stdout, stderr) = sdv(&["encode", name, "--iso", "0", "-o", s(&sdvf)]);
        assert!(ok, "{stderr}");
        assert!(stdout.contains("grid          24 x 24 x 24"), "{stdout}");
        let (ok, _, stderr) = sdv(&["encode", name, "-o", s(&sdvf)]);
        assert!(!ok && stderr.contains("needs --iso"), "{stderr}");
        let (ok, _, stderr) = sdv(&[
            "isosurface",
            name,
            "--iso",
            "0",
            "--dims",
            "2,2,2",
            "--type",
            "u8",
            "-o",
            s(&ply),
        ]);
        assert!(!ok && stderr.contains("takes no raw layout"), "{stderr}");
        let bad = dir.join("bad.nrrd");
        for (args, says) in [
            (vec!["field", "procedural:mixing:8x0x8"], "dimension y is 0"),
            (vec!["field", "procedural:swirl:8x8x8"], "unknown kind"),
            (vec!["field", "procedural:mixing:8x8x8:seed=x"], "seed 'x'"),
            (
                vec!["isosurface", "procedural:mixing:8x8", "--iso", "0"],
                "not three counts",
            ),
            (
                vec![
                    "encode",
                    "procedural:mixing:8x8x8:seed=1:seed=1",
                    "--iso",
                    "0",
                ],
                "twice",
            ),
            (
                vec![
                    "isosurface",
                    "procedural:mixing:4096x4096x4096",
                    "--iso",
                    "0",
                ],
                "only boxes",
            ),
            (
                vec!["field", "procedural:mixing:8x8x8", "--box", "0,0,0,8,7,7"],
                "x from 0 to 8 reaches outside",
            ),
            (
                vec!["field", "procedural:mixing:8x8x8", "--box", "0,5,0,7,4,7"],
                "y from 5 to 4 is empty",
            ),
            (
                vec![
                    "field",
                    "procedural:mixing:8x8x8",
                    "--box",
                    "0,0,0.2,7,7,0.7",
                ],
                "z from 0.2 to 0.7 holds no sample",
            ),
            (
                vec!["field", "procedural:mixing:8x8x8", "--box", "0,0,0,7,7"],
                "give six numbers",
            ),
        ] {
            let mut args = args.clone();
            args.extend(["-o", s(&bad)]);
            let (ok, _, stderr) = sdv(&args);
            assert!(!ok && stderr.contains(says), "{args:?}: {stderr}");
            assert!(!bad.exists(), "{args:?} left an output");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

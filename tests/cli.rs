//! The `sdv` command: bad input gives one clear error line and exit status 1, and leaves no
//! output file behind.

use std::path::{Path, PathBuf};
use std::process::Command;

fn sdv(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_sdv"))
        .args(args)
        .output()
        .expect("run sdv");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn data(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
        .to_string_lossy()
        .into_owned()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sdv-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `sdv remesh` on `input` and checks the single error line mentions every `needle`.
fn fails(input: &str, extra: &[&str], needles: &[&str]) {
    let dir = scratch("out");
    let out = dir.join("out.ply");
    let out_s = out.to_string_lossy().into_owned();
    let mut args = vec!["remesh", input, "-o", &out_s];
    args.extend_from_slice(extra);
    let (code, _, err) = sdv(&args);
    assert_eq!(code, 1, "{args:?}: {err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "one error line expected: {err}");
    assert!(lines[0].starts_with("sdv: error: "), "{err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: {err:?} should mention {n:?}");
    }
    assert!(!out.exists(), "no output may be left behind");
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        0,
        "no temp files either"
    );
}

#[test]
fn bad_inputs_give_one_clear_error() {
    let dir = scratch("in");
    let write = |name: &str, text: &[u8]| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_string_lossy().into_owned()
    };
    fails("/nonexistent/horse.ply", &[], &["/nonexistent/horse.ply"]);
    let unknown = write("mesh.xyz", b"1 2 3\n");
    fails(&unknown, &[], &["mesh.xyz", "xyz"]);
    let truncated = write(
        "short.ply",
        b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n\
          property float y\nproperty float z\nend_header\n\x00\x00",
    );
    fails(&truncated, &[], &["short.ply"]);
    let nan = write("nan.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\nnan 1 0\n3 0 1 2\n");
    fails(&nan, &[], &["nan.off", "non-finite"]);
    let empty = write("empty.obj", b"# nothing\n");
    fails(&empty, &[], &["empty.obj"]);
    let flat = write("point.off", b"OFF\n3 1 0\n1 1 1\n1 1 1\n1 1 1\n3 0 1 2\n");
    fails(&flat, &[], &["point.off", "degenerate"]);
    let bunny = data("bunny_npm.ply");
    fails(&bunny, &["--resolution", "0"], &["resolution 0"]);
    fails(
        &bunny,
        &["--resolution", "200000"],
        &["too large", "bunny_npm.ply"],
    );
    fails(&bunny, &["--cell=-1"], &["cell width"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn remesh_then_compare() {
    let dir = scratch("ok");
    let out = dir.join("eight.ply");
    let out_s = out.to_string_lossy().into_owned();
    let input = data("eight_cgal.off");
    let (code, stdout, err) = sdv(&["remesh", &input, "-o", &out_s, "--resolution", "48"]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("updates per sample"), "{stdout}");
    let (code, json, err) = sdv(&["compare", &input, &out_s, "--json", "--samples", "20000"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let psnr = v["psnr"].as_f64().unwrap();
    assert!(psnr > 45.0 && psnr < 90.0, "{psnr}");
    let (code, info, _) = sdv(&["info", &out_s]);
    assert_eq!(code, 0);
    assert!(info.contains("genus 2"), "{info}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `sdv encode --up` records the up axis (HEAD byte 61, version 1.1) and `sdv info` prints it;
/// `sdv render` and `sdv progressive` default to it, so a +Z-up file renders upright exactly as
/// with an explicit `--up z`, and unlike the +Y default of an unrecorded file.
#[test]
fn recorded_up_axis_renders_upright() {
    let dir = scratch("up");
    let p = |n: &str| dir.join(n).to_string_lossy().into_owned();
    let bunny = data("bunny_npm.ply");
    let enc = |out: &str, up: &[&str]| {
        let mut args = vec!["encode", &bunny, "-o", out, "--resolution", "28"];
        args.extend_from_slice(up);
        let (code, _, err) = sdv(&args);
        assert_eq!(code, 0, "{err}");
    };
    let (z, plain) = (p("z.sdv"), p("plain.sdv"));
    enc(&z, &["--up", "z"]);
    enc(&plain, &[]);
    let z_bytes = std::fs::read(&z).unwrap();
    let plain_bytes = std::fs::read(&plain).unwrap();
    // Only the version and byte 61 of HEAD (and HEAD's CRC) differ.
    assert_eq!(z_bytes.len(), plain_bytes.len());
    let diff: Vec<usize> = (0..z_bytes.len())
        .filter(|&i| z_bytes[i] != plain_bytes[i])
        .collect();
    let head = 16; // signature 8, HEAD length and tag 8
    assert_eq!(&diff[..2], &[head + 1, head + 61], "{diff:?}");
    assert!(diff[2..]
        .iter()
        .all(|&i| (head + 64..head + 68).contains(&i)));
    assert_eq!((z_bytes[head + 1], z_bytes[head + 61]), (1, 3));
    let info = |f: &str| -> serde_json::Value {
        let (code, out, err) = sdv(&["info", f, "--json"]);
        assert_eq!(code, 0, "{err}");
        serde_json::from_str(&out).unwrap()
    };
    assert_eq!(info(&z)["up"], "+z");
    assert_eq!(info(&z)["version"], "1.1");
    assert!(info(&plain)["up"].is_null());
    assert_eq!(info(&plain)["version"], "1.0");
    let (_, text, _) = sdv(&["info", &z]);
    assert!(text.contains("up axis       +Z"), "{text}");

    let render = |f: &str, out: &str, up: &[&str]| -> Vec<u8> {
        let mut args = vec![
            "render",
            f,
            "-o",
            out,
            "--size",
            "96x72",
            "--supersample",
            "1",
        ];
        args.extend_from_slice(up);
        let (code, _, err) = sdv(&args);
        assert_eq!(code, 0, "{err}");
        std::fs::read(out).unwrap()
    };
    let by_default = render(&z, &p("z.png"), &[]);
    let explicit = render(&z, &p("z_explicit.png"), &["--up", "z"]);
    let y_up = render(&z, &p("z_y.png"), &["--up", "y"]);
    assert_eq!(by_default, explicit, "a +Z file renders as with --up z");
    assert_ne!(by_default, y_up, "and --up still wins");
    assert_eq!(render(&plain, &p("plain.png"), &[]), y_up, "unrecorded: +Y");
    let sheet = |f: &str, out: &str, up: &[&str]| -> Vec<u8> {
        let mut args = vec![
            "progressive",
            f,
            "-o",
            out,
            "--bytes",
            "1500,all",
            "--size",
            "64x48",
            "--supersample",
            "1",
        ];
        args.extend_from_slice(up);
        let (code, _, err) = sdv(&args);
        assert_eq!(code, 0, "{err}");
        std::fs::read(out).unwrap()
    };
    assert_eq!(
        sheet(&z, &p("s.png"), &[]),
        sheet(&z, &p("s_z.png"), &["--up", "z"])
    );
    // A bad axis is one clear error.
    let (code, _, err) = sdv(&["encode", &bunny, "-o", &p("w.sdv"), "--up", "w"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("up axis 'w'"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Issue 25: `sdv encode` says where its file ends and why; `--depth full` keeps every pass
/// (a longer file whose first passes are the default file's).
#[test]
fn encode_reports_where_it_stops() {
    let dir = scratch("depth");
    let (floor, full) = (dir.join("floor.sdv"), dir.join("full.sdv"));
    let enc = |out: &Path, extra: &[&str]| {
        let out = out.to_string_lossy().into_owned();
        let mut args = vec!["encode", "--resolution", "64", "-o", &out];
        let input = data("footbones.ply");
        args.push(&input);
        args.extend_from_slice(extra);
        let (code, stdout, err) = sdv(&args);
        assert_eq!(code, 0, "{args:?}: {err}");
        stdout
            .lines()
            .find(|l| l.starts_with("depth "))
            .unwrap_or_else(|| panic!("no depth line in {stdout}"))
            .to_string()
    };
    let line = enc(&floor, &[]);
    assert!(
        line.contains("floor: stopped after pass") && line.contains("against the input"),
        "{line}"
    );
    assert!(line.contains("--depth full keeps them"), "{line}");
    let line = enc(&full, &["--depth", "full"]);
    assert!(line.contains("full: every bit plane"), "{line}");
    let (a, b) = (
        std::fs::read(&floor).unwrap(),
        std::fs::read(&full).unwrap(),
    );
    assert!(a.len() < b.len(), "{} {}", a.len(), b.len());
    let (code, _, err) = sdv(&[
        "encode",
        &data("footbones.ply"),
        "-o",
        "x.sdv",
        "--depth",
        "deep",
    ]);
    assert_eq!(code, 2, "clap refuses an unknown depth: {err}");
    assert!(err.contains("--depth"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Corner `i` (0..8) of the unit cube: bit 0 is x, bit 1 y, bit 2 z.
fn box_corner(i: usize) -> [f64; 3] {
    [(i & 1) as f64, (i >> 1 & 1) as f64, (i >> 2 & 1) as f64]
}

/// An OFF box with corner `i` at `corner(i)` (the unit cube's corners moved), its 12
/// triangles wound outward as the unit cube's.
fn box_off(corner: impl Fn(usize) -> [f64; 3]) -> String {
    let mut off = String::from("OFF\n8 12 0\n");
    for i in 0..8 {
        let p = corner(i);
        off += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    for f in [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ] {
        off += &format!(
            "3 {} {} {}\n3 {} {} {}\n",
            f[0], f[1], f[2], f[0], f[2], f[3]
        );
    }
    off
}

/// A tilted cube's PSNR after `sdv remesh` with `--extractor`, and the output's `sdv info`.
fn remesh_cube(dir: &Path, extractor: &str) -> (f64, String) {
    // A unit cube turned about two axes, so that no face or edge lies along the grid.
    let (a, b) = (0.5f64, 0.3f64);
    let turn = |p: [f64; 3]| {
        let (x, y) = (
            p[0] * a.cos() - p[1] * a.sin(),
            p[0] * a.sin() + p[1] * a.cos(),
        );
        let (y, z) = (y * b.cos() - p[2] * b.sin(), y * b.sin() + p[2] * b.cos());
        [x, y, z]
    };
    let off = box_off(|i| turn(box_corner(i).map(|c| c - 0.5)));
    let input = dir.join("cube.off");
    std::fs::write(&input, off).unwrap();
    let input = input.to_string_lossy().into_owned();
    let out = dir.join(format!("cube_{extractor}.ply"));
    let out = out.to_string_lossy().into_owned();
    let args = ["remesh", &input, "-o", &out, "--resolution", "24"];
    let (code, _, err) = sdv(&[&args[..], &["--extractor", extractor]].concat());
    assert_eq!(code, 0, "{err}");
    let (code, json, err) = sdv(&["compare", &input, &out, "--json", "--samples", "20000"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let (code, info, err) = sdv(&["info", &out]);
    assert_eq!(code, 0, "{err}");
    (v["psnr"].as_f64().unwrap(), info)
}

/// `--extractor dual` (issue 25, sharp features) keeps a cube's edges and corners that marching
/// cubes rounds off, as a closed genus-0 surface; levels of detail refuse it with one error.
#[test]
fn dual_contouring_keeps_corners() {
    let dir = scratch("dual");
    let (mc, _) = remesh_cube(&dir, "mc");
    let (dual, info) = remesh_cube(&dir, "dual");
    assert!(
        dual > mc + 6.0,
        "dual {dual} dB against marching cubes {mc} dB"
    );
    assert!(
        info.contains("1 components, 0 boundary edges, 0 non-manifold edges"),
        "{info}"
    );
    assert!(info.contains("genus 0"), "{info}");
    let sdv_file = dir.join("cube.sdv").to_string_lossy().into_owned();
    let input = dir.join("cube.off").to_string_lossy().into_owned();
    let (code, _, err) = sdv(&["encode", &input, "-o", &sdv_file, "--resolution", "24"]);
    assert_eq!(code, 0, "{err}");
    let glb = dir.join("cube.glb");
    let glb_s = glb.to_string_lossy().into_owned();
    let args = ["decode", &sdv_file, "-o", &glb_s, "--bytes", "1KB,all"];
    let (code, _, err) = sdv(&[&args[..], &["--extractor", "dual"]].concat());
    assert_eq!(code, 1);
    assert!(
        err.contains("--extractor dual") && err.lines().count() == 1,
        "{err}"
    );
    assert!(!glb.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `sdv remesh` of a slab thinner than a cell says that the surface is empty instead of writing
/// an empty mesh without a word (issue 25, thin parts); a cube's remesh has no warning.
#[test]
fn remesh_says_when_a_thin_part_vanishes() {
    let dir = scratch("thin");
    // A 10 x 10 x 0.05 box: at resolution 24 a cell is about 0.42 wide.
    let off = box_off(|i| {
        let c = box_corner(i);
        [c[0] * 10.0, c[1] * 10.0, c[2] * 0.05]
    });
    let input = dir.join("slab.off");
    std::fs::write(&input, off).unwrap();
    let input = input.to_string_lossy().into_owned();
    let out = dir.join("slab.ply").to_string_lossy().into_owned();
    let (code, stdout, err) = sdv(&["remesh", &input, "-o", &out, "--resolution", "24"]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("0 triangles"), "{stdout}");
    assert!(
        stdout.contains("warning       the surface is empty"),
        "{stdout}"
    );
    let (code, stdout, err) = sdv(&["remesh", &input, "-o", &out, "--cell", "0.01"]);
    assert_eq!(code, 0, "{err}");
    assert!(!stdout.contains("warning"), "{stdout}");
    std::fs::remove_dir_all(&dir).unwrap();
}

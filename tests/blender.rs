//! The Blender add-on (`blender_addon/`, issue 8) in a real Blender: `blender_addon/build.sh`
//! builds the extension zip around a fresh `libsdv.so` and validates it with Blender's
//! `blender_ext.py`, then `blender_addon/tests/test_blender.py` runs under the `bpy` module of
//! `.venv-blender/` (installed by `tests/run.sh`) with `BLENDER_USER_RESOURCES` in a scratch
//! folder: it installs the zip, exports a subdivided monkey, imports it at three budgets and
//! imports broken files, then runs the regression tests of issue 22 (sign rules and empty
//! surfaces, flat shading, the level default, axes and scale with the round trips through
//! `.sdv` and through `sdv decode -o x.glb` and Blender's glTF importer, progress and Esc,
//! quality targets, export limits, Collection Exporters, the memory refusal). The `ROUND TRIP`
//! lines of its log give the bounding-box offsets in cells. A missing venv fails the test; it
//! never passes silently.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = root().join("target/blender-test").join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

fn run(cmd: &mut Command) -> String {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"));
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{cmd:?} failed ({}):\n--- stdout\n{stdout}\n--- stderr\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

#[test]
fn addon_in_blender() {
    let python = std::env::var_os("SDV_BLENDER_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join(".venv-blender/bin/python"));
    let probe = Command::new(&python)
        .args(["-c", "import bpy; print(bpy.app.version_string)"])
        .output();
    match probe {
        Ok(out) if out.status.success() => {}
        Ok(out) => panic!(
            "{} cannot import bpy ({}); run `bash tests/run.sh` to install bpy 5.0.1 into \
             .venv-blender:\n{}",
            python.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr)
        ),
        Err(e) => panic!(
            "no Blender Python at {} ({e}); run `bash tests/run.sh` to install bpy 5.0.1 into \
             .venv-blender (or set SDV_BLENDER_PYTHON)",
            python.display()
        ),
    }

    // build.sh runs `cargo build --release -p sdv-ffi` and packs that libsdv.so.
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out_dir = scratch("package");
    let built = run(Command::new("bash")
        .arg(root().join("blender_addon/build.sh"))
        .arg(&out_dir)
        .env("PATH", path_with_cargo(&cargo)));
    let zip = PathBuf::from(
        built
            .lines()
            .last()
            .expect("build.sh prints the zip")
            .trim(),
    );
    assert!(zip.is_file(), "build.sh made no zip: {}", zip.display());
    let so = root().join("target/release/libsdv.so");

    let work = scratch("work");
    let user = scratch("user-resources");
    let log = run(Command::new(&python)
        .arg(root().join("blender_addon/tests/test_blender.py"))
        .arg(&zip)
        .arg(env!("CARGO_BIN_EXE_sdv"))
        .arg(&work)
        .env("BLENDER_USER_RESOURCES", &user)
        .env("SDV_LIBRARY_BUILT", &so)
        .env_remove("SDV_LIBRARY"));
    println!("{log}");
    assert!(
        log.contains("ALL OK"),
        "test_blender.py did not finish:\n{log}"
    );
}

/// PATH with the directory of the `cargo` running this test first, for build.sh.
fn path_with_cargo(cargo: &str) -> std::ffi::OsString {
    let mut dirs: Vec<PathBuf> = Path::new(cargo)
        .parent()
        .into_iter()
        .map(Into::into)
        .collect();
    if let Some(p) = std::env::var_os("PATH") {
        dirs.extend(std::env::split_paths(&p));
    }
    std::env::join_paths(dirs).expect("PATH")
}

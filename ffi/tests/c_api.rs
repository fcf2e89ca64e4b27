//! The C ABI as C programmers get it: `ffi/install.sh` installs the freshly built `libsdv.so`
//! and `libsdv.a` into a scratch prefix, `pkg-config` gives the flags, and `tests/sdv_test.c`
//! is compiled with `gcc -std=c99 -Wall -Wextra -Werror -pedantic` against the shared and the
//! static library and once as C++ with `g++`, then each binary runs under valgrind (required when
//! `CI` is set; `tests/run.sh` installs it). The examples are compiled and run too.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const STRICT_C: &[&str] = &["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"];
const STRICT_CXX: &[&str] = &[
    "-x",
    "c++",
    "-std=c++11",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-pedantic",
];

fn ffi_dir() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The directory cargo built `libsdv.so` and `libsdv.a` into for this test run: `cargo test`
/// leaves them in `<target>/<profile>/deps` beside the test binary (`cargo build` also copies
/// them up a level).
fn built_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    let deps = exe.parent().expect("deps dir").to_path_buf();
    let profile = deps.parent().expect("profile dir").to_path_buf();
    let source = std::fs::metadata(ffi_dir().join("src/lib.rs"))
        .and_then(|m| m.modified())
        .expect("ffi/src/lib.rs");
    for dir in [deps, profile] {
        let so = dir.join("libsdv.so");
        if so.exists() && dir.join("libsdv.a").exists() {
            let built = std::fs::metadata(&so).and_then(|m| m.modified()).unwrap();
            assert!(
                built >= source,
                "{} is older than ffi/src/lib.rs",
                so.display()
            );
            return dir;
        }
    }
    panic!("libsdv.so and libsdv.a not found beside {}", exe.display());
}

fn run(cmd: &mut Command) -> Output {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?} failed ({}):\n--- stdout\n{}\n--- stderr\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn words(out: &Output) -> Vec<String> {
    String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .map(String::from)
        .collect()
}

fn have(tool: &str) -> bool {
    Command::new(tool)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

#[test]
fn c_programs_pass_under_valgrind() {
    let built = built_dir();
    let scratch =
        PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("c_api_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&scratch);
    let prefix = scratch.join("prefix");
    std::fs::create_dir_all(&prefix).unwrap();
    run(Command::new("bash")
        .arg(ffi_dir().join("install.sh"))
        .arg(&prefix)
        .arg(&built));
    let lib = prefix.join("lib");

    // The SONAME is libsdv.so.<ABI major>, the name install.sh gave the file.
    let soname = format!("libsdv.so.{}", sdv::SDV_ABI_VERSION >> 8);
    let dynamic = run(Command::new("readelf").arg("-d").arg(lib.join(&soname)));
    let dynamic = String::from_utf8_lossy(&dynamic.stdout).to_string();
    assert!(
        dynamic.contains(&format!("Library soname: [{soname}]")),
        "{dynamic}"
    );

    let pkg = |args: &[&str]| {
        words(&run(Command::new("pkg-config")
            .args(args)
            .arg("sdv")
            .env("PKG_CONFIG_PATH", lib.join("pkgconfig"))))
    };
    let cflags = pkg(&["--cflags"]);
    let libs = pkg(&["--libs"]);
    assert!(libs.contains(&"-lsdv".to_string()), "{libs:?}");
    // Static: the archive itself, then the system libraries pkg-config lists as private.
    let mut static_libs = vec![lib.join("libsdv.a").display().to_string()];
    static_libs.extend(
        pkg(&["--static", "--libs"])
            .into_iter()
            .filter(|w| w != "-lsdv"),
    );
    let rpath = format!("-Wl,-rpath,{}", lib.display());

    let test_c = ffi_dir().join("tests/sdv_test.c");
    let builds: [(&str, &str, &[&str], &[String]); 3] = [
        ("c_shared", "gcc", STRICT_C, &libs),
        ("c_static", "gcc", STRICT_C, &static_libs),
        ("cxx_shared", "g++", STRICT_CXX, &libs),
    ];
    let mut bins = Vec::new();
    for (name, cc, flags, link) in builds {
        let bin = scratch.join(name);
        run(Command::new(cc)
            .args(flags)
            .arg(&test_c)
            .args(["-x", "none"])
            .args(&cflags)
            .args(link)
            .args(["-lm", &rpath, "-o"])
            .arg(&bin));
        let needed = run(Command::new("readelf").arg("-d").arg(&bin));
        let needed = String::from_utf8_lossy(&needed.stdout).to_string();
        assert_eq!(
            needed.contains(&format!("[{soname}]")),
            !name.contains("static"),
            "{name}: {needed}"
        );
        bins.push(bin);
    }

    let valgrind = have("valgrind");
    assert!(
        valgrind || std::env::var_os("CI").is_none(),
        "valgrind is needed in CI (tests/run.sh installs it)"
    );
    if !valgrind {
        eprintln!("valgrind not found: running the C tests without it");
    }
    let mesh = ffi_dir().join("../tests/data/bunny_npm.ply");
    // The three runs are independent: run them at once.
    let results: Vec<Output> = std::thread::scope(|s| {
        let handles: Vec<_> = bins
            .iter()
            .map(|bin| {
                let (mesh, scratch) = (&mesh, &scratch);
                s.spawn(move || {
                    let dir =
                        scratch.join(format!("{}.d", bin.file_name().unwrap().to_string_lossy()));
                    std::fs::create_dir_all(&dir).unwrap();
                    let mut cmd = if valgrind {
                        let mut c = Command::new("valgrind");
                        c.args(["-q", "--error-exitcode=99", "--leak-check=full"])
                            .arg(bin);
                        c
                    } else {
                        Command::new(bin)
                    };
                    run(cmd.arg(mesh).arg(&dir))
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (bin, out) in bins.iter().zip(&results) {
        let text = String::from_utf8_lossy(&out.stdout);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            text.contains(" checks, 0 failed"),
            "{}: {text}",
            bin.display()
        );
        assert!(
            stderr.trim().is_empty(),
            "{}: valgrind or the program said:\n{stderr}",
            bin.display()
        );
    }
    println!("{}", String::from_utf8_lossy(&results[0].stdout));

    // The examples: strict C against the shared library, run once each.
    for example in ["minimal", "progressive"] {
        let bin = scratch.join(example);
        run(Command::new("gcc")
            .args(STRICT_C)
            .arg(ffi_dir().join(format!("examples/{example}.c")))
            .args(&cflags)
            .args(&libs)
            .args([&rpath, "-o"])
            .arg(&bin));
    }
    let half = scratch.join("half.ply");
    let out = run(Command::new(scratch.join("minimal")).arg(&mesh).arg(&half));
    assert!(words(&out).contains(&"triangles".to_string()), "{out:?}");
    assert!(std::fs::metadata(&half).unwrap().len() > 1000);
    run(Command::new(scratch.join("progressive"))
        .arg(&mesh)
        .arg(&scratch)
        .arg("700"));
    for q in 1..=4 {
        assert!(
            scratch.join(format!("progress_{q}.ply")).exists(),
            "quarter {q}"
        );
    }
    let _ = std::fs::remove_dir_all(&scratch);
}

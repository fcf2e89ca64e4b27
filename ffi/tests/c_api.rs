//! The C ABI as C programmers get it: `ffi/install.sh` installs the freshly built `libsdv.a`
//! (and the shared library it links from it) into a scratch prefix, `pkg-config` gives the
//! flags, and `tests/sdv_test.c` is compiled with `gcc -std=c99 -Wall -Wextra -Werror -pedantic`
//! against the shared and (with `pkg-config --static`) the static library and once as C++ with
//! `g++`, then each binary runs under valgrind (required when `CI` is set; `tests/run.sh`
//! installs it), as does `tests/sdv_threads.c` (concurrent callers, leaks). The examples are
//! compiled and run too, and the header is compiled as C89.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The functions of ABI 1.0, which keep the symbol version SDV_1.0.
const OLD_FUNCTIONS: &[&str] = &[
    "sdv_abi_version",
    "sdv_buffer_data",
    "sdv_buffer_free",
    "sdv_buffer_size",
    "sdv_decoder_append",
    "sdv_decoder_decode",
    "sdv_decoder_free",
    "sdv_decoder_info",
    "sdv_decoder_new",
    "sdv_decoder_open",
    "sdv_encode",
    "sdv_encode_options_init",
    "sdv_encode_volume",
    "sdv_last_error",
    "sdv_mesh_free",
    "sdv_mesh_indices",
    "sdv_mesh_positions",
    "sdv_mesh_read_file",
    "sdv_mesh_triangle_count",
    "sdv_mesh_vertex_count",
    "sdv_mesh_write_file",
    "sdv_set_threads",
    "sdv_status_name",
    "sdv_version",
    "sdv_version_string",
    "sdv_volume_extract_mesh",
    "sdv_volume_free",
    "sdv_volume_grid",
    "sdv_volume_sample_count",
    "sdv_volume_samples",
];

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

/// The header compiles as strict C89 (issue 22: no trailing enum comma, no `//` comments).
#[test]
fn header_is_c89() {
    use std::io::Write;
    let mut cc = Command::new("gcc")
        .args([
            "-std=c89",
            "-pedantic",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-fsyntax-only",
        ])
        .arg("-I")
        .arg(ffi_dir())
        .args(["-x", "c", "-"])
        .stdin(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("gcc");
    cc.stdin
        .take()
        .unwrap()
        .write_all(b"#include <sdv.h>\nint main(void) { return SDV_ERR_NULL == SDV_OK; }\n")
        .unwrap();
    let out = cc.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "sdv.h is not C89:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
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

    // The real name libsdv.so.<ABI major>.<ABI minor>.<patch>, its SONAME libsdv.so.<major>,
    // and the links; both libraries stripped.
    let (major, minor) = (sdv::SDV_ABI_VERSION >> 8, sdv::SDV_ABI_VERSION & 0xff);
    let soname = format!("libsdv.so.{major}");
    let real = format!("{soname}.{minor}.{}", env!("CARGO_PKG_VERSION_PATCH"));
    let link = |name: &str| std::fs::read_link(lib.join(name)).unwrap_or_default();
    assert_eq!(link(&soname), PathBuf::from(&real));
    assert_eq!(link("libsdv.so"), PathBuf::from(&soname));
    let dynamic = run(Command::new("readelf").arg("-d").arg(lib.join(&real)));
    let dynamic = String::from_utf8_lossy(&dynamic.stdout).to_string();
    assert!(
        dynamic.contains(&format!("Library soname: [{soname}]")),
        "{dynamic}"
    );
    for file in [&real, "libsdv.a"] {
        let sections = run(Command::new("readelf").arg("-S").arg(lib.join(file)));
        let sections = String::from_utf8_lossy(&sections.stdout).to_string();
        assert!(!sections.contains(".debug_info"), "{file} is not stripped");
    }

    // Every function of sdv.h is exported, each with the symbol version of ffi/sdv.map, and
    // nothing else is.
    let header = std::fs::read_to_string(ffi_dir().join("sdv.h")).unwrap();
    let mut declared: Vec<String> = header
        .split(|c: char| c.is_whitespace() || c == '*')
        .filter_map(|w| w.split_once('(').map(|(name, _)| name))
        .filter(|w| w.starts_with("sdv_") && w.chars().all(|c| c.is_alphanumeric() || c == '_'))
        .map(String::from)
        .collect();
    declared.sort();
    declared.dedup();
    let symbols = run(Command::new("objdump").arg("-T").arg(lib.join(&real)));
    let mut exported: Vec<(String, String)> = String::from_utf8_lossy(&symbols.stdout)
        .lines()
        .filter(|l| l.contains(" .text"))
        .filter_map(|l| {
            let w: Vec<&str> = l.split_whitespace().collect();
            let (name, version) = (w.last()?, w.get(w.len().checked_sub(2)?)?);
            Some((name.to_string(), version.to_string()))
        })
        .collect();
    exported.sort();
    let names: Vec<&String> = exported.iter().map(|(n, _)| n).collect();
    assert_eq!(names, declared.iter().collect::<Vec<_>>());
    for (name, version) in &exported {
        let want = match OLD_FUNCTIONS.contains(&name.as_str()) {
            true => "SDV_1.0",
            false => "SDV_1.1",
        };
        assert_eq!(version, want, "{name}");
    }

    let pkg = |args: &[&str]| {
        words(&run(Command::new("pkg-config")
            .args(args)
            .arg("sdv")
            .env("PKG_CONFIG_PATH", lib.join("pkgconfig"))))
    };
    let cflags = pkg(&["--cflags"]);
    let libs = pkg(&["--libs"]);
    assert!(libs.contains(&"-lsdv".to_string()), "{libs:?}");
    // Static: what pkg-config --static says, alone (issue 22: it linked the .so before).
    let static_libs = pkg(&["--static", "--libs"]);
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
                    cmd.arg(mesh).arg(&dir);
                    // The quality-target test once (it takes minutes under valgrind).
                    if !bin.ends_with("c_shared") {
                        cmd.arg("quick");
                    }
                    run(&mut cmd)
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

    // Concurrent callers and worker threads (issue 22): every worker joined before its call
    // returns, and no leak, definite or possible.
    let threads = scratch.join("threads");
    run(Command::new("gcc")
        .args(STRICT_C)
        .arg(ffi_dir().join("tests/sdv_threads.c"))
        .args(&cflags)
        .args(&libs)
        .args(["-pthread", &rpath, "-o"])
        .arg(&threads));
    let mut cmd = if valgrind {
        let mut c = Command::new("valgrind");
        c.args([
            "-q",
            "--error-exitcode=99",
            "--leak-check=full",
            "--errors-for-leak-kinds=definite,possible",
        ])
        .arg(&threads);
        c
    } else {
        Command::new(&threads)
    };
    let out = run(&mut cmd);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains(" checks, 0 failed"), "{text}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.trim().is_empty(), "threads: {stderr}");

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

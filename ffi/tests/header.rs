//! The committed `ffi/sdv.h` must be what cbindgen makes of `src/lib.rs` now.
//! `SDV_BLESS=1 cargo test --release -p sdv-ffi --test header` rewrites it.

use std::path::Path;

#[test]
fn committed_header_matches_cbindgen() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let mut fresh = Vec::new();
    cbindgen::Builder::new()
        .with_config(config)
        .with_src(dir.join("src/lib.rs"))
        .generate()
        .expect("cbindgen generates sdv.h")
        .write(&mut fresh);
    let path = dir.join("sdv.h");
    if std::env::var_os("SDV_BLESS").is_some() {
        std::fs::write(&path, &fresh).expect("write sdv.h");
    }
    let committed = std::fs::read(&path).unwrap_or_default();
    assert!(
        committed == fresh,
        "ffi/sdv.h differs from what cbindgen generates from ffi/src/lib.rs; regenerate it with \
         SDV_BLESS=1 cargo test --release -p sdv-ffi --test header"
    );
}

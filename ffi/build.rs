//! Gives the shared library its SONAME, `libsdv.so.<ABI major>`: the major of
//! `SDV_ABI_VERSION` in `src/lib.rs` (`tests/c_api.rs` checks that they agree).

const ABI_MAJOR: u32 = 1;

fn main() {
    println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libsdv.so.{ABI_MAJOR}");
    println!("cargo:rerun-if-changed=build.rs");
}

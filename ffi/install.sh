#!/usr/bin/env bash
# Installs the C library:
#   PREFIX/include/sdv.h
#   PREFIX/lib/libsdv.so.A.B.P  (A.B the ABI version, P the release's patch; SONAME libsdv.so.A;
#                                symbols versioned by ffi/sdv.map) and the links libsdv.so.A and
#                                libsdv.so
#   PREFIX/lib/libsdv.a
#   PREFIX/lib/pkgconfig/sdv.pc and sdv-lib.pc (`pkg-config --libs sdv` links the shared
#                                library, `pkg-config --static --libs sdv` the static one)
# Both libraries are stripped; with SDV_DEBUG_DIR=DIR the shared library's debug information
# is kept in DIR/libsdv.so.A.B.P.debug (found by gdb through its .gnu_debuglink).
# SDV_NO_GLTF=1 leaves glTF/GLB mesh reading out (9 crates fewer: about half the build time;
# those files are then SDV_ERR_NOT_SUPPORTED).
# Usage: ffi/install.sh [PREFIX] [BUILT_DIR]   (PREFIX defaults to /usr/local; BUILT_DIR, a
# directory holding an already built libsdv.a, skips the cargo build).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
prefix="${1:-/usr/local}"
built="${2:-}"
if [ -z "$built" ]; then
    # The static library alone: the shared one is linked from it below.
    features=()
    if [ -n "${SDV_NO_GLTF:-}" ]; then features=(--no-default-features); fi
    (cd "$here/.." && cargo rustc --release -p sdv-ffi --lib --crate-type staticlib "${features[@]}")
    built="${CARGO_TARGET_DIR:-$here/../target}/release"
fi
abi="$(sed -n 's/^pub const SDV_ABI_VERSION: u32 = 0x\([0-9a-fA-F]*\);/\1/p' "$here/src/lib.rs")"
major=$((16#$abi >> 8))
minor=$((16#$abi & 255))
patch="$(sed -n 's/^version = "[0-9]*\.[0-9]*\.\([0-9]*\)"$/\1/p' "$here/Cargo.toml" | head -n1)"
version="$(sed -n 's/^version = "\(.*\)"$/\1/p' "$here/Cargo.toml" | head -n1)"
if ! grep -q "^const ABI_MAJOR: u32 = $major;" "$here/build.rs"; then
    echo "install.sh: ffi/build.rs's ABI_MAJOR is not $major, the major of SDV_ABI_VERSION" >&2
    exit 1
fi
soname="libsdv.so.$major"
real="$soname.$minor.$patch"
# What the Rust standard library needs from the system (`rustc --print native-static-libs`).
native="-lgcc_s -lutil -lrt -lpthread -lm -ldl -lc"

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cc -shared -o "$work/$real" -Wl,-soname,"$soname" -Wl,--version-script="$here/sdv.map" \
    -Wl,--gc-sections -Wl,--whole-archive "$built/libsdv.a" -Wl,--no-whole-archive $native
if [ -n "${SDV_DEBUG_DIR:-}" ]; then
    mkdir -p "$SDV_DEBUG_DIR"
    objcopy --only-keep-debug "$work/$real" "$SDV_DEBUG_DIR/$real.debug"
    objcopy --add-gnu-debuglink="$SDV_DEBUG_DIR/$real.debug" "$work/$real"
fi
strip --strip-unneeded "$work/$real"
strip --strip-debug -o "$work/libsdv.a" "$built/libsdv.a"

mkdir -p "$prefix/include" "$prefix/lib/pkgconfig"
install -m 644 "$here/sdv.h" "$prefix/include/sdv.h"
install -m 755 "$work/$real" "$prefix/lib/$real"
ln -sf "$real" "$prefix/lib/$soname"
ln -sf "$soname" "$prefix/lib/libsdv.so"
install -m 644 "$work/libsdv.a" "$prefix/lib/libsdv.a"
for pc in sdv sdv-lib; do
    sed -e "s|^prefix=.*|prefix=$prefix|" -e "s|^Version: .*|Version: $version|" \
        -e "s|@NATIVE@|$native|" "$here/$pc.pc" >"$prefix/lib/pkgconfig/$pc.pc"
done
echo "installed libsdv $version (ABI $major.$minor) into $prefix (pkg-config: PKG_CONFIG_PATH=$prefix/lib/pkgconfig)"

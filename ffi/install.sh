#!/usr/bin/env bash
# Installs the C library: PREFIX/include/sdv.h, PREFIX/lib/libsdv.so.1 (with the libsdv.so
# link), PREFIX/lib/libsdv.a and PREFIX/lib/pkgconfig/sdv.pc.
# Usage: ffi/install.sh [PREFIX] [BUILT_DIR]   (PREFIX defaults to /usr/local; BUILT_DIR, the
# directory holding an already built libsdv.so and libsdv.a, skips the cargo build).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
prefix="${1:-/usr/local}"
built="${2:-}"
if [ -z "$built" ]; then
    (cd "$here/.." && cargo build --release -p sdv-ffi)
    built="${CARGO_TARGET_DIR:-$here/../target}/release"
fi
soname="$(sed -n 's/^const ABI_MAJOR: u32 = \([0-9]*\);/libsdv.so.\1/p' "$here/build.rs")"
mkdir -p "$prefix/include" "$prefix/lib/pkgconfig"
install -m 644 "$here/sdv.h" "$prefix/include/sdv.h"
install -m 755 "$built/libsdv.so" "$prefix/lib/$soname"
ln -sf "$soname" "$prefix/lib/libsdv.so"
install -m 644 "$built/libsdv.a" "$prefix/lib/libsdv.a"
sed "s|^prefix=.*|prefix=$prefix|" "$here/sdv.pc" >"$prefix/lib/pkgconfig/sdv.pc"
echo "installed libsdv into $prefix (pkg-config: PKG_CONFIG_PATH=$prefix/lib/pkgconfig)"

#!/usr/bin/env bash
# Builds the Blender extension zip with this platform's libsdv inside:
#   bash blender_addon/build.sh [OUTPUT_DIR]        (default: target/blender)
# It runs `cargo build --release -p sdv-ffi` (skip with SDV_LIBRARY=/path/to/libsdv.so), stages
# the add-on with the library in lib/ and the platform added to the manifest, then Blender's own
# `blender_ext.py build` and `validate` make and check the zip. blender_ext.py is found in
# $BLENDER_EXT, in the bpy package of .venv-blender (tests/run.sh installs it), or on the PATH
# as `blender` (then `blender --command extension build` is used).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$here/.."
out="$(mkdir -p "${1:-$root/target/blender}" && cd "${1:-$root/target/blender}" && pwd)"

case "$(uname -s)-$(uname -m)" in
    Linux-x86_64) platform=linux-x64 lib=libsdv.so ;;
    Linux-aarch64) platform=linux-arm64 lib=libsdv.so ;;
    Darwin-x86_64) platform=macos-x64 lib=libsdv.dylib ;;
    Darwin-arm64) platform=macos-arm64 lib=libsdv.dylib ;;
    *) echo "build.sh: unsupported platform $(uname -s)-$(uname -m)" >&2; exit 1 ;;
esac

so="${SDV_LIBRARY:-}"
if [ -z "$so" ]; then
    (cd "$root" && cargo build --release -p sdv-ffi)
    so="${CARGO_TARGET_DIR:-$root/target}/release/$lib"
fi
[ -f "$so" ] || { echo "build.sh: $so not found" >&2; exit 1; }

stage="$out/stage/sdv_io"
rm -rf "$out/stage"
mkdir -p "$stage/lib"
cp "$here"/__init__.py "$here"/sdv_lib.py "$here"/blender_io.py "$here"/jobs.py "$here"/README.md "$stage/"
cp "$so" "$stage/lib/$lib"
# The release profile keeps debug info (Cargo.toml); the add-on does not need it.
if command -v strip >/dev/null 2>&1; then
    case "$lib" in
        *.so) strip --strip-debug "$stage/lib/$lib" ;;
        *.dylib) strip -S "$stage/lib/$lib" ;;
    esac
fi
# `platforms` belongs in the manifest's top-level table, before [permissions].
awk -v p="$platform" '/^\[permissions\]/ { print "platforms = [\"" p "\"]\n" } { print }' \
    "$here/blender_manifest.toml" >"$stage/blender_manifest.toml"

ext="${BLENDER_EXT:-}"
if [ -z "$ext" ]; then
    ext="$(ls "$root"/.venv-blender/lib/python3*/site-packages/bpy/*/scripts/addons_core/bl_pkg/cli/blender_ext.py 2>/dev/null | head -n 1 || true)"
fi
zip="$out/sdv_io-$(sed -n 's/^version = "\(.*\)"/\1/p' "$here/blender_manifest.toml")-$platform.zip"
py="$root/.venv-blender/bin/python"
[ -x "$py" ] || py=python3
if [ -n "$ext" ]; then
    "$py" "$ext" build --source-dir "$stage" --output-filepath "$zip"
    "$py" "$ext" validate "$zip"
elif command -v blender >/dev/null 2>&1; then
    blender --command extension build --source-dir "$stage" --output-filepath "$zip"
    blender --command extension validate "$zip"
else
    echo "build.sh: no blender_ext.py (run tests/run.sh, or set BLENDER_EXT) and no blender" >&2
    exit 1
fi
echo "$zip"

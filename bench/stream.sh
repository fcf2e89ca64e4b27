#!/usr/bin/env bash
# The streaming measurement of issue 23: builds bench/stream.c against the C library
# (cargo's cdylib in target/release, from ffi/sdv.h) and runs it.
# Usage: bench/stream.sh [FILE.sdv] [PIECE] [THREADS]   (default: the horse encoded at resolution 256,
# SDV_HORSE=path/to/horse.ply, 1024-byte pieces, the library's default of 1 thread)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$here/.."
# SDV_NO_BUILD=1 runs against the library already built.
if [ -z "${SDV_NO_BUILD:-}" ]; then (cd "$root" && cargo build --release -q -p sdv-ffi); fi
lib="${CARGO_TARGET_DIR:-$root/target}/release"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
# cargo's cdylib carries the SONAME libsdv.so.1 (ffi/build.rs): link it under that name.
ln -s "$lib/libsdv.so" "$out/libsdv.so.1"
cc -O2 -std=c99 -D_POSIX_C_SOURCE=200809L -Wall -Wextra -I"$root/ffi" -o "$out/stream" \
    "$here/stream.c" "$out/libsdv.so.1" -Wl,-rpath,"$out"
file="${1:-}"
if [ -z "$file" ]; then
  (cd "$root" && cargo build --release -q --bin sdv)
  file="$out/horse256.sdv"
  "$lib/sdv" encode "${SDV_HORSE:-/work/shared/data/meshes/horse.ply}" --resolution 256 \
      -o "$file" >/dev/null
fi
"$out/stream" "$file" "${2:-1024}" "${3:-1}"

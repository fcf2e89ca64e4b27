#!/usr/bin/env bash
# The whole test suite, from a fresh clone: installs what the tests need, then runs them.
# Used by .ci/run and quoted in the README.
set -euo pipefail
cd "$(dirname "$0")/.."
# The C ABI tests (ffi/tests/c_api.rs) compile C and C++ and run them under valgrind.
need=()
for tool in gcc:gcc g++:g++ pkg-config:pkg-config readelf:binutils valgrind:valgrind; do
    command -v "${tool%%:*}" >/dev/null 2>&1 || need+=("${tool#*:}")
done
if [ "${#need[@]}" -gt 0 ]; then
    apt-get update
    DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends "${need[@]}"
fi
cargo test --release --workspace

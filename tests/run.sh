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

# Node.js and the Khronos glTF validator (npm gltf-validator) for tests/export.rs.
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
    apt-get update
    DEBIAN_FRONTEND=noninteractive apt-get install -y nodejs npm
fi
if [ ! -f target/npm/node_modules/gltf-validator/package.json ]; then
    npm install --prefix target/npm --no-audit --no-fund --no-save gltf-validator@2.0.0-dev.3.10
fi

cargo test --release --workspace

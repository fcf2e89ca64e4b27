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

# Blender as a Python module (bpy 5.0.1 from PyPI, on Python 3.11) in .venv-blender, for
# tests/blender.rs. BLENDER_USER_RESOURCES is pointed at a scratch folder by the test itself.
if ! .venv-blender/bin/python -c "import bpy" >/dev/null 2>&1; then
    if ! command -v python3.11 >/dev/null 2>&1; then
        apt-get update
        DEBIAN_FRONTEND=noninteractive apt-get install -y python3.11 python3.11-venv
    fi
    rm -rf .venv-blender
    python3.11 -m venv .venv-blender
    .venv-blender/bin/pip install --quiet bpy==5.0.1
    if ! .venv-blender/bin/python -c "import bpy" >/dev/null 2>&1; then
        # The libraries bpy links that a minimal image may lack.
        apt-get update
        DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends libx11-6 \
            libxrender1 libxxf86vm1 libxfixes3 libxi6 libxkbcommon0 libsm6 libgl1 libegl1
    fi
    .venv-blender/bin/python -c "import bpy; print('bpy', bpy.app.version_string)"
fi

# Python 3 with numpy for the reference decoder (spec/reference, tests/conformance.rs).
if [ ! -x .venv-spec/bin/python ]; then
  python3 -m venv .venv-spec || {
    rm -rf .venv-spec
    apt-get update -q && apt-get install -y -q python3-venv
    python3 -m venv .venv-spec
  }
fi
.venv-spec/bin/python -c 'import numpy' 2>/dev/null || .venv-spec/bin/pip install -q numpy
cargo test --release --workspace

#!/usr/bin/env bash
# The whole test suite, from a fresh clone: installs what the tests need, then runs them.
# Used by .ci/run and quoted in the README.
set -euo pipefail
cd "$(dirname "$0")/.."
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

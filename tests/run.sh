#!/usr/bin/env bash
# The whole test suite, from a fresh clone: installs what the tests need, then runs them.
# Used by .ci/run and quoted in the README.
set -euo pipefail
cd "$(dirname "$0")/.."
# Python 3 with numpy for the reference decoder (spec/reference, tests/conformance.rs).
[ -x .venv-spec/bin/python ] || python3 -m venv .venv-spec
.venv-spec/bin/python -c 'import numpy' 2>/dev/null || .venv-spec/bin/pip install -q numpy
cargo test --release --workspace

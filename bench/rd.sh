#!/usr/bin/env bash
# Rate–distortion benchmark: builds sdv, makes the benchmark's own Python environment
# (pymeshlab, DracoPy, pysz, scikit-image), then runs bench/rd.py. Arguments go to rd.py.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --bin sdv
venv=bench/.venv
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q numpy pymeshlab DracoPy pysz scikit-image
fi
"$venv/bin/python" bench/rd.py "$@"

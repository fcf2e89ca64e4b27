#!/usr/bin/env bash
# Rate–distortion benchmark: builds sdv (unless SDV names a binary already built), makes the
# benchmark's own Python environment (numpy, pymeshlab, DracoPy, pysz, scikit-image), then runs
# bench/rd.py. Arguments go to rd.py. Everything runs at the lowest CPU priority: it is a
# benchmark, meant to be run beside other work (the load is noted in bench/results/rd_peers.md).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -z "${SDV:-}" ]; then
  nice -n 19 cargo build --release --bin sdv
fi
venv=bench/.venv
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q numpy pymeshlab DracoPy pysz scikit-image
fi
exec nice -n 19 "$venv/bin/python" bench/rd.py "$@"

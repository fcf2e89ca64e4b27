#!/usr/bin/env bash
# Speed and memory benchmark (issue 6): builds sdv and the stage timer, installs the peers
# (Debian's python3-openvdb via apt-get; libigl and scikit-image from PyPI into the script's own
# venv under target/), then runs bench/speed.py. Arguments go to speed.py (--runs N, ...).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --bin sdv --example speed_stages
if ! /usr/bin/python3 -c 'import pyopenvdb' 2>/dev/null; then
  apt-get update -q
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q python3-openvdb
fi
venv=${SDV_SPEED_VENV:-target/speed-venv}
if ! "$venv/bin/python" -c 'import igl, skimage' 2>/dev/null; then
  /usr/bin/python3 -m venv "$venv"
  "$venv/bin/pip" install -q numpy libigl scikit-image
fi
"$venv/bin/python" bench/speed.py "$@"

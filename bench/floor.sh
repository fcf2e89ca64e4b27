#!/usr/bin/env bash
# Issue 25 part 1: the default file (`--depth floor`) against the full-depth file (`--depth full`)
# on every shared mesh (at the CLI's default resolution and at 192) and on the shared fields.
# Prints a markdown table: bytes and PSNR of each (`sdv compare` against the input at its default
# 500,000 samples: a measurement independent of the encoder's own 200,000-sample one), the
# difference, where the default stopped, and the encode times (wall and user CPU, `/usr/bin/time`).
#
# usage: bench/floor.sh [SDV_BINARY] [DATA_DIR]      (after `cargo build --release --bin sdv`)
set -euo pipefail
S=${1:-$(dirname "$0")/../target/release/sdv}
D=${2:-/work/shared/data}
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT

# PSNR of mesh $2 against $1, or "none" when $2 has no triangles (a surface thinner than a cell).
psnr() { "$S" compare "$1" "$2" --json 2>/dev/null | sed -n 's/.*"psnr": *\([-0-9.einfINF]*\).*/\1/p' | grep . || echo none; }

# Encodes with the extra arguments "$@" twice (default, --depth full) and prints one row.
row() {
  local name=$1 ref=$2; shift 2
  local t
  t=$( { /usr/bin/time -f "%e %U" "$S" encode "$@" -o "$T/d.sdv" >"$T/d.log"; } 2>&1 | tail -1)
  local td=${t%% *} ud=${t##* }
  t=$( { /usr/bin/time -f "%e %U" "$S" encode "$@" -o "$T/f.sdv" --depth full >/dev/null; } 2>&1 | tail -1)
  local tf=${t%% *} uf=${t##* }
  "$S" decode "$T/d.sdv" -o "$T/d.ply" >/dev/null
  "$S" decode "$T/f.sdv" -o "$T/f.ply" >/dev/null
  local bd bf pd pf stop
  bd=$(stat -c %s "$T/d.sdv"); bf=$(stat -c %s "$T/f.sdv")
  pd=$(psnr "$ref" "$T/d.ply"); pf=$(psnr "$ref" "$T/f.ply")
  stop=$(sed -n 's/^depth *//p' "$T/d.log" | sed 's/ (plane.*//; s/: the whole.*//; s/ (.*//')
  awk -v n="$name" -v bd="$bd" -v bf="$bf" -v pd="$pd" -v pf="$pf" -v s="$stop" \
      -v td="$td" -v ud="$ud" -v tf="$tf" -v uf="$uf" 'BEGIN {
    dd = (pd == "none" || pf == "none") ? "-" : sprintf("%+.2f", pd - pf)
    if (pd != "none") pd = sprintf("%.2f", pd)
    if (pf != "none") pf = sprintf("%.2f", pf)
    printf "| %s | %d | %s | %d | %s | %s | %.0f %% | %s | %s / %s | %s / %s |\n",
      n, bd, pd, bf, pf, dd, 100 * bd / bf, s, td, ud, tf, uf }'
}

echo "| input | default bytes | default dB | full bytes | full dB | Δ dB | size | stop | default s (wall / user) | full s (wall / user) |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for m in "$D"/meshes/*.*; do
  b=$(basename "$m")
  row "$b, 128" "$m" "$m"
  row "$b, 192" "$m" "$m" --resolution 192
done
# Fields: the reference is the field's own isosurface (`sdv isosurface`), the grid the field's.
for spec in "neghip_64x64x64_uint8.nhdr 60" "neghip_64x64x64_uint8.nhdr 150" \
            "headsq_64x64x93_int16le.nhdr 500" "skull_2.9_64x64x64_float32.inr 2.9" \
            "ironProt_68x68x68_uint8.vtk 128" "HeadMRVolume.mhd 50"; do
  set -- $spec
  "$S" isosurface "$D/volumes/$1" --iso "$2" -o "$T/ref.ply" >/dev/null
  row "$1 --iso $2" "$T/ref.ply" "$D/volumes/$1" --iso "$2"
done

#!/usr/bin/env bash
# Draw the arm view of every structural effect into a folder (default docs/figures/structural):
# for each two-link scenario of scenarios/structural/ and scenarios/structural_demo/everything.toml,
# a 16 s run of ct logged to a temporary file, then `armlab plot` of that log (path, error, and the
# arm with its rotors, bending links, pendulum, wall and contact forces).
#
# Usage: scripts/structural_figures.sh [ARMLAB] [OUT_DIR]
# Deterministic: the same files, byte for byte, on every run (tests/structural_figures.rs checks
# the committed ones).
set -euo pipefail
cd "$(dirname "$0")/.."
armlab="${1:-./target/release/armlab}"
out="${2:-docs/figures/structural}"
mkdir -p "$out"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
for f in scenarios/structural/*.toml scenarios/structural_demo/everything.toml; do
  name="$(basename "$f" .toml)"
  case "$name" in *_3l) continue ;; esac
  "$armlab" run "$f" --controller ct --set timing.duration_s=16.0 --out "$tmp/$name.mcap" > /dev/null
  "$armlab" plot "$tmp/$name.mcap" --out "$out/$name.png" > /dev/null
  echo "$out/$name.png"
done

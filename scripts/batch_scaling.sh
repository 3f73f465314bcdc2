#!/usr/bin/env bash
# How a sweep's throughput grows with the batch size B (cases per rapier world per thread) and
# with the thread count: the README's "Performance" table. Runs `armlab sweep` on a sweep file
# (default: sweeps/paper_1000.toml cut to 200 cases of 4 s) for each B and thread count, and prints
# cases per second and the ratio to B = 1 on the same thread count. Writes nothing into the tree.
#
#   scripts/batch_scaling.sh [SWEEP.toml] [B...]
set -euo pipefail
cd "$(dirname "$0")/.."
bin=./target/release/armlab
[ -x "$bin" ] || cargo build --release --quiet
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
sweep="${1:-}"
if [ -z "$sweep" ]; then
  sweep="$tmp/paper_200.toml"
  sed -e "s|^base = .*|base = \"$PWD/scenarios/paper.toml\"|" \
      -e 's|count = 200|count = 40|' \
      -e 's|"model.perturbation=0.3"|"model.perturbation=0.3", "timing.duration_s=4.0"|' \
      sweeps/paper_1000.toml > "$sweep"
fi
shift || true
batches=("${@:-1 4 8 16 32 64}")
echo "$sweep; load average $(cut -d' ' -f1-3 /proc/loadavg)"
echo "| B | threads | wall (s) | cases/s | × B = 1 |"
echo "|---:|---:|---:|---:|---:|"
for threads in 1 2; do
  base=""
  for b in ${batches[*]}; do
    start=$(date +%s.%N)
    $bin sweep "$sweep" --threads "$threads" --batch "$b" > "$tmp/out"
    end=$(date +%s.%N)
    # The table's first line: "sweep `name`: N cases".
    cases="$(head -1 "$tmp/out" | sed -E 's/.*: ([0-9]+) cases.*/\1/')"
    python3 - "$b" "$threads" "$start" "$end" "$cases" "$base" <<'PY' > "$tmp/row"
import sys
b, t, s, e, n, base = sys.argv[1:]
wall = float(e) - float(s); rate = int(n) / wall
ratio = "1.00" if not base else f"{rate / float(base):.2f}"
print(f"| {b} | {t} | {wall:.2f} | {rate:.1f} | {ratio} |")
print(rate)
PY
    head -1 "$tmp/row"
    [ -z "$base" ] && base="$(tail -1 "$tmp/row")"
  done
done

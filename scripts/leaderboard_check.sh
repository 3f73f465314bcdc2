#!/usr/bin/env bash
# Open a benchmark leaderboard page from disk in headless Debian chromium and check it as a reader
# sees it (scripts/leaderboard_check.mjs): no console or page error, nothing fetched, the table
# and every chart drawn, sorting working. Prints a JSON report; saves a full-page screenshot.
#
# Usage: scripts/leaderboard_check.sh DIR SCREENSHOT.png   (DIR from `armlab benchmark --out-dir`)
# Installs what is missing (see browser_deps.sh). Exit status: 0 = every check holds, 1 = one
# fails, 2 = bad usage or a browser that could not be driven.
set -euo pipefail
if [ "$#" -ne 2 ] || [ ! -f "$1/leaderboard.html" ] || [ ! -f "$1/results.json" ]; then
  echo "usage: $0 DIR SCREENSHOT.png (DIR holding leaderboard.html and results.json)" >&2
  exit 2
fi
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
log() { echo "leaderboard_check: $*" >&2; }
# shellcheck source=browser_deps.sh
source "$here/browser_deps.sh"
mkdir -p "$(dirname "$2")"
CHROMIUM="$chromium" exec node "$here/leaderboard_check.mjs" "$1/leaderboard.html" "$1/results.json" "$2"

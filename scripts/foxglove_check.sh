#!/usr/bin/env bash
# Open an armlab MCAP log with a layout in a real Foxglove Studio web build and report what the
# viewer says: its data-source problems and its topic list (JSON on stdout), plus a screenshot.
#
# Usage: scripts/foxglove_check.sh LOG.mcap LAYOUT.json SCREENSHOT.png
#        scripts/foxglove_check.sh ws://127.0.0.1:8765 LAYOUT.json SCREENSHOT.png   (live server)
#
# The viewer is the web bundle that npm @foxglove/studio-base@1.48.0 ships
# (node_modules/@foxglove/studio-base/assets/index.js, a UMD library bundle with react/react-dom as
# externals; the package has no index.html, so scripts/foxglove/web/ holds a small web root).
# It runs in Debian's chromium, headless, driven by playwright-core; the log is served over
# HTTP with Range support and opened as a "remote file" data source
# (?ds=remote-file&ds.url=...); the layout is preloaded into the app's layout storage.
#
# Installs what is missing, idempotently: Debian `chromium` (apt-get, needs root) and the pinned
# npm packages of scripts/foxglove/package-lock.json (npm ci into scripts/foxglove/node_modules,
# redone only when the lock file changes).
#
# Exit status: 0 = no problem listed and all six armlab topics listed; 1 = problems or missing
# topics; 2 = bad usage or the viewer could not be driven.
# Environment: CHROMIUM (default /usr/bin/chromium), FOXGLOVE_CHECK_SEEK (fraction of the log to
# seek to before the screenshot, default 0.75), FOXGLOVE_CHECK_SETTLE_S (default 5),
# FOXGLOVE_CHECK_TIMEOUT_S (default 120), FOXGLOVE_CHECK_TOPICS (comma-separated required topics).
set -euo pipefail

if [ "$#" -ne 3 ]; then
  echo "usage: $0 LOG.mcap LAYOUT.json SCREENSHOT.png" >&2
  exit 2
fi
files=("$2")
case "$1" in ws://* | wss://*) ;; *) files+=("$1") ;; esac
for f in "${files[@]}"; do
  if [ ! -f "$f" ]; then
    echo "$0: no such file: $f" >&2
    exit 2
  fi
done

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
log() { echo "foxglove_check: $*" >&2; }

# shellcheck source=browser_deps.sh
source "$here/browser_deps.sh"

mkdir -p "$(dirname "$3")"
CHROMIUM="$chromium" exec node "$here/foxglove_check.mjs" "$1" "$2" "$3"

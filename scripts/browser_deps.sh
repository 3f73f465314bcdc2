# Sourced by the browser checks (foxglove_check.sh, leaderboard_check.sh): installs what is
# missing, idempotently, and sets `chromium`: Debian `chromium` (apt-get, needs root) and the
# pinned npm packages of scripts/foxglove/package-lock.json (npm ci into
# scripts/foxglove/node_modules, redone only when the lock file changes). Needs `here` (the
# scripts folder) and `log` (a function that prints a message to stderr).
pkg="$here/foxglove"
chromium="${CHROMIUM:-/usr/bin/chromium}"

# --- chromium (Debian package) ----------------------------------------------------------------
if [ ! -x "$chromium" ]; then
  if [ "$(id -u)" -ne 0 ]; then
    log "$chromium is missing and installing it needs root: apt-get install -y chromium"
    exit 2
  fi
  log "installing Debian chromium (apt-get)"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq >&2
  apt-get install -y -qq chromium >&2
fi

# --- node packages (pinned by package-lock.json) ----------------------------------------------
if ! command -v node >/dev/null || ! command -v npm >/dev/null; then
  log "node and npm are needed (Node 18 or newer)"
  exit 2
fi
lock_sum="$(sha256sum "$pkg/package-lock.json" | cut -d' ' -f1)"
stamp="$pkg/node_modules/.armlab-lock-sha256"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$lock_sum" ] ||
  [ ! -f "$pkg/node_modules/@foxglove/studio-base/assets/index.js" ]; then
  log "installing npm packages into $pkg/node_modules (npm ci)"
  (cd "$pkg" && npm ci --no-audit --no-fund --loglevel=error >&2)
  echo "$lock_sum" >"$stamp"
fi

#!/usr/bin/env bash
# Issue 5's browser test: a real mothership with 3 real robots, the dashboard in Debian's headless
# Chromium driven by playwright-core (web/test/e2e.mjs), then the panels' other interactions
# (web/test/panels.mjs), the sea state (web/test/sea.mjs), the WebSocket banner (web/test/banner.mjs)
# and the chart under a GeoJSON mission (web/test/chart.mjs: the mothership serves the MBTiles file
# of scripts/make-test-tiles.py) against the same mothership.
# Screenshots go to artifacts/browser/.
# Installs Chromium (apt) and playwright-core (npm, no browser download) when missing.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v chromium >/dev/null 2>&1; then
  echo "installing Debian's chromium"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi
if [ ! -d web/test/node_modules/playwright-core ]; then
  (cd web/test && PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 npm ci --no-audit --no-fund --loglevel=error)
fi

bin=${MOTHERSHIP_BIN:-target/debug/mothership}
[ -x "$bin" ] || { echo "$bin missing: cargo build --workspace --bins" >&2; exit 1; }
work=$(mktemp -d)
instance="br$$"
token="browser-e2e-token"
out=artifacts/browser
rm -rf "$out"; mkdir -p "$out"

# the dashboard's binary-frame reader against the mothership's pinned frame (no server needed)
node web/test/frame.mjs
python3 scripts/make-test-tiles.py "$work/test.mbtiles"
"$bin" --port 0 --robots 3 --time-scale 20 --db "$work/m.db" --instance "$instance" \
  --token "$token" --tiles "$work/test.mbtiles" >"$work/stdout" 2>"$out/mothership.log" &
pid=$!
cleanup() {
  kill "$pid" 2>/dev/null || true
  wait "$pid" 2>/dev/null || true
  rm -rf "$work" "/tmp/skimmer-iox/$instance" /dev/shm/sk_"$instance"_* 2>/dev/null || true
}
trap cleanup EXIT

url=""
for _ in $(seq 1 300); do
  url=$(sed -n 's/.*listening on \(http:[^ ]*\).*/\1/p' "$work/stdout" | head -n1)
  [ -n "$url" ] && break
  kill -0 "$pid" 2>/dev/null || { cat "$out/mothership.log" >&2; exit 1; }
  sleep 0.1
done
[ -n "$url" ] || { echo "the mothership did not start" >&2; exit 1; }
echo "mothership at $url"
timeout 300 node web/test/e2e.mjs "$url" "$token" "$out" 240
timeout 120 node web/test/panels.mjs "$url" "$token" "$out"
timeout 120 node web/test/sea.mjs "$url" "$token" "$out"
timeout 60 node web/test/banner.mjs "$url" "$out/ws-banner.png" 4
timeout 120 node web/test/chart.mjs "$url" "$token" "$out"

#!/usr/bin/env bash
# The dashboard's frame rate against a real fleet, this tree's web/ against an older commit's, in
# turn (BENCHMARKS.md "The dashboard at fleet scale", web/README.md "Performance").
#
#   scripts/dashboard-perf.sh [ROBOTS=1000] [ROBOTS_PER_WORKER=125] [SECS=15] [ROUNDS=2] [OLD_REV=c6da18e]
#
# Starts target/release/mothership (build it first: cargo build --release --bins) with ROBOTS robots
# in real time flying the demo mission, serves each web/ through web/dev/proxy.mjs (so both talk to
# the same mothership), and runs web/test/perf.mjs (headless Chromium, robot r1 selected) for SECS
# on each, ROUNDS times, alternating. Prints one line per run. OLD_REV's page asks for JSON frames
# (it predates the binary ones); its handler time does not count JSON.parse, this tree's counts
# the decoding.
set -euo pipefail
cd "$(dirname "$0")/.."
robots=${1:-1000}
per=${2:-125}
secs=${3:-15}
rounds=${4:-2}
old=${5:-c6da18e}
bin=target/release/mothership
[ -x "$bin" ] || { echo "$bin missing: cargo build --release --bins" >&2; exit 1; }
[ -d web/test/node_modules/playwright-core ] || (cd web/test && PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 npm ci --no-audit --no-fund --loglevel=error)

work=$(mktemp -d)
instance="dp$$"
git archive "$old" web | tar -x -C "$work"
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
  rm -rf "$work" "/tmp/skimmer-iox/$instance" /dev/shm/sk_"$instance"_* 2>/dev/null || true
}
trap cleanup EXIT

"$bin" --port 0 --robots "$robots" --robots-per-worker "$per" --time-scale 1 --demo \
  --db "$work/m.db" --instance "$instance" --token perf >"$work/stdout" 2>"$work/stderr" &
pids+=($!)
url=""
for _ in $(seq 1 300); do
  url=$(sed -n 's/.*listening on \(http:[^ ]*\).*/\1/p' "$work/stdout" | head -n1)
  [ -n "$url" ] && break
  sleep 0.1
done
[ -n "$url" ] || { echo "the mothership did not start" >&2; cat "$work/stderr" >&2; exit 1; }
free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
p_new=$(free_port)
node web/dev/proxy.mjs --port "$p_new" --to "${url%/}" >/dev/null 2>&1 &
pids+=($!)
p_old=$(free_port)
node "$work/web/dev/proxy.mjs" --port "$p_old" --to "${url%/}" >/dev/null 2>&1 &
pids+=($!)
echo "mothership at $url with $robots robots ($per a worker); this tree's web/ on :$p_new, $old's on :$p_old"
sleep 15 # the fleet up and the mission dispatched

summary='import json,sys; s=json.load(sys.stdin); n=max(1,s["ws_state_frames"]); print("fps %5.1f  draw mean/p95 %5.2f/%5.2f ms  interval mean/p95 %5.1f/%5.1f ms  state frames %4.1f/s  %7d B/frame  handler %.2f ms/frame" % (s["frames"]/s["seconds"], s["draw_ms_mean"], s["draw_ms_p95"], s["interval_ms_mean"], s["interval_ms_p95"], s["ws_state_frames_per_s"], s.get("ws_state_bytes_mean", 0), s["ws_handler_ms_total"]/n))'
for r in $(seq 1 "$rounds"); do
  for which in new old; do
    port=$p_new; label="this tree"
    [ "$which" = old ] && { port=$p_old; label="$old"; }
    line=$(timeout $((secs + 60)) node web/test/perf.mjs "http://127.0.0.1:$port/" "$secs" | python3 -c "$summary")
    printf '%s  %-9s  %s  load %s\n' "$r" "$label" "$line" "$(cut -d' ' -f1 /proc/loadavg)"
  done
done

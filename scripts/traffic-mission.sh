#!/usr/bin/env bash
# Flies one mission with N robots headless and prints how close their hulls came (the mission
# report's separation), its coverage and its sim time: the figures of README "Robots that share
# the water".
#
#   scripts/traffic-mission.sh [N] [mothership flags...]     e.g.  scripts/traffic-mission.sh 10 --avoidance on
#
# The map: one 160 m × 100 m region of 0.1 kg/m² north of the robots' start line, N robots of 40 kg
# hoppers (about four runs each for 10). Uses $MOTHERSHIP_BIN, else target/release when built, else
# target/debug (cargo build [--release] --workspace --bins); KEEP_LOG=FILE keeps its log;
# TIME_SCALE=S flies it at time scale S (default 0, headless); MISSION=FILE flies that mission
# JSON instead (N must match its fleet). Loopback, a port the OS picks, its own iceoryx2 instance
# and database in a temporary directory.
set -euo pipefail
if [[ "${1:-}" == "-h" || "${1:-}" == "--help" ]]; then sed -n 2,12p "$0"; exit 0; fi
N="${1:-10}"; shift || true
cd "$(dirname "$0")/.."
BIN=${MOTHERSHIP_BIN:-target/release/mothership}; [[ -x $BIN ]] || BIN=target/debug/mothership
[[ -x $BIN ]] || { echo "build first: cargo build --workspace --bins" >&2; exit 1; }
DIR=$(mktemp -d); trap 'kill $PID 2>/dev/null; wait $PID 2>/dev/null; [[ -n ${KEEP_LOG:-} ]] && cp "$DIR/err" "$KEEP_LOG"; rm -rf "$DIR"' EXIT
MOTHERSHIP_TOKEN=t "$BIN" --robots "$N" --time-scale "${TIME_SCALE:-0}" --port 0 --db "$DIR/m.db" --instance "tm$$" "$@" \
  > "$DIR/out" 2> "$DIR/err" &
PID=$!
for _ in $(seq 1 100); do grep -q "listening on" "$DIR/out" 2>/dev/null && break; sleep 0.2; done
URL=$(grep -o "http://[0-9.:]*" "$DIR/out" | head -1)
[[ -n $URL ]] || { cat "$DIR/err" >&2; exit 1; }
for _ in $(seq 1 120); do curl -sf "$URL/api/v1/healthz" | grep -q "\"robots_up\":$N," && break; sleep 0.5; done
if [[ -n ${MISSION:-} ]]; then cp "$MISSION" "$DIR/mission.json"; else
python3 - "$N" > "$DIR/mission.json" <<'PY'
import json, sys
n = int(sys.argv[1])
print(json.dumps({"map": {"frame": "local", "mothership": [0, 0], "regions": [{
    "polygon": [[-40, 40], [120, 40], [120, 140], [-40, 140]], "density_kg_per_m2": 0.1}]},
    "fleet": [{"id": f"r{i}", "capacity_kg": 40.0} for i in range(1, n + 1)]}))
PY
fi
curl -sf -H "Authorization: Bearer t" -H 'content-type: application/json' \
  -d @"$DIR/mission.json" "$URL/api/v1/missions" > "$DIR/created"
ID=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['id'])" "$DIR/created")
for _ in $(seq 1 1200); do
  S=$(curl -sf "$URL/api/v1/missions/$ID" | python3 -c "import json,sys; print(json.load(sys.stdin)['status'])")
  [[ $S == done || $S == failed || $S == cancelled ]] && break; sleep 0.5
done
curl -sf "$URL/api/v1/missions/$ID/report" | python3 -c "
import json, sys
r = json.load(sys.stdin); c = json.load(open('$DIR/created'))['plan']['totals']
s = r['separation']
print(f\"status $S; covered {r['covered_fraction']:.4f} by mass; {r['total']['sim_time_s']:.0f} s sim \"
      f\"(planned makespan {c['makespan_s']:.0f} s, {c['dock_wait_s']:.0f} s at the dock)\")
print(f\"separation: min {s['min_separation_m']} m, {s['near_misses']} near misses, {s['contacts']} contacts \"
      f\"(safety distance {s['safety_distance_m']} m)\")"

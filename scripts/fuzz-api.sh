#!/usr/bin/env bash
# Fuzzes the mothership's API from its own OpenAPI document with schemathesis (PyPI), against a
# real mothership (2 robots, time scale 0) on 127.0.0.1 with a fresh database and iceoryx2
# instance. Needs the debug binaries (cargo build --workspace --bins). Creates .venv/ when missing.
# scripts/schemathesis.toml holds the three rejections of schema-valid requests that no schema can
# state (it says why); everything else runs with schemathesis' defaults.
#   scripts/fuzz-api.sh [MAX_EXAMPLES_PER_OPERATION]   (default 100; the seed is fixed: 6)
set -euo pipefail
cd "$(dirname "$0")/.."
SCHEMATHESIS_VERSION=4.32.5
EXAMPLES="${1:-100}"
BIN="${CARGO_TARGET_DIR:-target}/debug/mothership"
if [ ! -x .venv/bin/schemathesis ] || ! .venv/bin/schemathesis --version | grep -q "$SCHEMATHESIS_VERSION"; then
    python3 -m venv .venv
    .venv/bin/pip install --quiet "schemathesis==$SCHEMATHESIS_VERSION"
fi
TMP="$(mktemp -d)"
INSTANCE="fuzz$$"
"$BIN" --port 0 --robots 2 --time-scale 0 --token fuzz-token --db "$TMP/m.db" \
    --instance "$INSTANCE" >"$TMP/out.txt" 2>"$TMP/err.txt" &
PID=$!
cleanup() {
    kill "$PID" 2>/dev/null || true
    wait "$PID" 2>/dev/null || true
    rm -rf "$TMP" "/tmp/skimmer-iox/$INSTANCE"
}
trap cleanup EXIT
URL=""
for _ in $(seq 1 300); do
    URL="$(grep -o 'listening on http://[0-9.:]*' "$TMP/out.txt" | sed 's/listening on //' || true)"
    [ -n "$URL" ] && break
    sleep 0.1
done
[ -n "$URL" ] || { echo "the mothership did not start"; cat "$TMP/err.txt"; exit 1; }
.venv/bin/schemathesis --config-file scripts/schemathesis.toml run "$URL/api/v1/openapi.json" \
    --url "$URL" -H "Authorization: Bearer fuzz-token" --checks all \
    --max-examples "$EXAMPLES" --seed 6 --workers 1 --request-timeout 20
if grep -q "panicked" "$TMP/err.txt"; then
    echo "the mothership panicked:"; grep -A5 panicked "$TMP/err.txt"; exit 1
fi
kill -0 "$PID" || { echo "the mothership died"; exit 1; }
echo "schemathesis: no failure; the mothership did not panic"

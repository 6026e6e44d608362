#!/usr/bin/env bash
# The README's test command: everything CI checks, in the order CI checks it.
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy"
cargo clippy --workspace --all-targets --locked -- -D warnings
echo "== cargo build (the binaries the end-to-end tests run)"
cargo build --workspace --bins --locked
echo "== cargo test"
cargo test --workspace --locked
echo "== schemathesis: fuzz the API from its OpenAPI document (venv in .venv/)"
scripts/fuzz-api.sh
echo "== browser end-to-end test (Chromium, playwright-core)"
scripts/browser-e2e.sh


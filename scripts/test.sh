#!/usr/bin/env bash
# The project's whole test suite: Rust unit, integration and CLI tests, then the cross-checks against
# Python packages (toppra, fmpy, mcap, eclipse-zenoh) in a virtual environment this script creates.
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== Python environment =="
scripts/pyenv.sh
echo "== FMUs =="
scripts/build-fmus.sh

echo "== Rust tests (release) =="
cargo test --workspace --release

if [ -d tests/python ] && ls tests/python/test_*.py >/dev/null 2>&1; then
  echo "== Python cross-checks =="
  # `cargo test --workspace --release` above built target/release/tspvc and tspvc-bridge (the integration
  # tests need them); building them again with `cargo build -p …` would recompile the dependencies with
  # another feature set.
  bin="${CARGO_TARGET_DIR:-target}/release"
  test -x "$bin/tspvc" && test -x "$bin/tspvc-bridge"
  .venv/bin/python -m pytest -q tests/python
fi

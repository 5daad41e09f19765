#!/usr/bin/env bash
# Set up the venv with the bench packages (Pinocchio), then compare tspvc with Pinocchio.
# Arguments go to bench/compare.py, e.g.  bench/run.sh --no-cargo   or
#   bench/run.sh --group tick --names tick=tick_terms
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/pyenv.sh" --bench >&2
exec "$ROOT/.venv/bin/python" "$ROOT/bench/compare.py" "$@"

#!/usr/bin/env bash
# Create or update the project's Python virtual environment at <repo>/.venv.
#
#   scripts/pyenv.sh           test packages   (scripts/requirements-test.txt)
#   scripts/pyenv.sh --bench   test + bench    (adds scripts/requirements-bench.txt: Pinocchio)
#   scripts/pyenv.sh --force   reinstall even if the stamp says the venv is up to date
#
# Idempotent: a stamp file (.venv/.pyenv-stamp) records a hash of the requirement
# lists and the base interpreter version; a second run with the same lists does
# nothing (well under a second). Non-interactive, so it runs under CI=true with
# no stdin. The last line printed is the venv's python, relative to the repo root.
#
# Environment: PYTHON=/path/to/python3 picks the base interpreter (default:
# python3.11 if present, else python3).
set -euo pipefail

SCRIPT_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$SCRIPT_DIR/.." && pwd)"
VENV_REL=".venv"
VENV="$ROOT/$VENV_REL"
STAMP="$VENV/.pyenv-stamp"
REQ_TEST="$SCRIPT_DIR/requirements-test.txt"
REQ_BENCH="$SCRIPT_DIR/requirements-bench.txt"
# Bump when the way this script installs changes, to invalidate old stamps.
SCHEMA="pyenv.sh/1"

log() { printf 'pyenv: %s\n' "$*"; }
die() { printf 'pyenv: error: %s\n' "$*" >&2; exit 1; }

BENCH=0
FORCE=0
for arg in "$@"; do
    case "$arg" in
        --bench) BENCH=1 ;;
        --force) FORCE=1 ;;
        -h|--help) sed -n '2,14p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) die "unknown argument: $arg (try --help)" ;;
    esac
done

export PIP_NO_INPUT=1 PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_PROGRESS_BAR=off
exec </dev/null

# Serialise concurrent runs (e.g. two test jobs starting at once) on this script's own file.
if command -v flock >/dev/null 2>&1; then
    exec 9<"${BASH_SOURCE[0]}"
    flock 9
fi

[ -f "$REQ_TEST" ] || die "missing $REQ_TEST"
[ "$BENCH" = 0 ] || [ -f "$REQ_BENCH" ] || die "missing $REQ_BENCH"

# --- base interpreter ------------------------------------------------------
if [ -n "${PYTHON:-}" ]; then
    BASE_PY="$PYTHON"
elif command -v python3.11 >/dev/null 2>&1; then
    BASE_PY=python3.11
else
    BASE_PY=python3
fi
command -v "$BASE_PY" >/dev/null 2>&1 || die "no Python interpreter '$BASE_PY' found"
BASE_VER="$("$BASE_PY" -c 'import sys; print("%d.%d.%d" % sys.version_info[:3])')"
"$BASE_PY" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 9) else 1)' \
    || die "Python >= 3.9 needed, $BASE_PY is $BASE_VER"

hash_of() { # hash of the schema, the base Python version and the given files' contents
    { printf '%s\n%s\n' "$SCHEMA" "$BASE_VER"; cat "$@"; } | sha256sum | cut -d' ' -f1
}
TEST_HASH="$(hash_of "$REQ_TEST")"
BENCH_HASH=""
[ "$BENCH" = 0 ] || BENCH_HASH="$(hash_of "$REQ_TEST" "$REQ_BENCH")"

stamp_has() { [ -f "$STAMP" ] && grep -qxF "$1" "$STAMP"; }

VENV_PY="$VENV/bin/python"
venv_ok() {
    [ -x "$VENV_PY" ] || return 1
    local v
    v="$("$VENV_PY" -c 'import sys; print("%d.%d.%d" % sys.version_info[:3])' 2>/dev/null)" || return 1
    [ "$v" = "$BASE_VER" ]
}

# --- fast path ---------------------------------------------------------------
if [ "$FORCE" = 0 ] && venv_ok && stamp_has "test=$TEST_HASH" \
        && { [ "$BENCH" = 0 ] || stamp_has "bench=$BENCH_HASH"; }; then
    log "up to date ($VENV_REL, Python $BASE_VER$([ "$BENCH" = 1 ] && echo ', with bench packages'))"
    echo "$VENV_REL/bin/python"
    exit 0
fi

START=$SECONDS

# --- create ----------------------------------------------------------------
if ! venv_ok; then
    log "creating $VENV_REL with $BASE_PY (Python $BASE_VER)"
    "$BASE_PY" -m venv --clear "$VENV" \
        || die "python -m venv failed (on Debian's own python3: apt-get install python3-venv)"
    log "upgrading pip in $VENV_REL"
    "$VENV_PY" -m pip install --quiet --upgrade 'pip>=24'
else
    log "reusing $VENV_REL (Python $BASE_VER)"
fi

# --- install -----------------------------------------------------------------
REQ_ARGS=(-r "$REQ_TEST")
WHAT="scripts/requirements-test.txt"
if [ "$BENCH" = 1 ]; then
    REQ_ARGS+=(-r "$REQ_BENCH")
    WHAT="$WHAT + scripts/requirements-bench.txt"
fi
log "installing $WHAT"
"$VENV_PY" -m pip install --quiet "${REQ_ARGS[@]}"

log "checking installed dependencies (pip check)"
"$VENV_PY" -m pip check >/dev/null || { "$VENV_PY" -m pip check >&2 || true; die "pip check failed"; }

# Import smoke test: module names for the pinned distributions.
MODULES="numpy, toppra, fmpy, mcap, zenoh, rosbags, pytest, pinocchio"
log "importing $MODULES"
"$VENV_PY" -c "import $MODULES" || die "import check failed"

# --- stamp -------------------------------------------------------------------
{
    echo "test=$TEST_HASH"
    if [ "$BENCH" = 1 ]; then
        echo "bench=$BENCH_HASH"
    elif [ -f "$STAMP" ]; then
        grep '^bench=' "$STAMP" || true   # still valid only if the test list is unchanged
    fi
} >"$STAMP.tmp"
mv "$STAMP.tmp" "$STAMP"
log "done in $((SECONDS - START)) s; stamp $VENV_REL/.pyenv-stamp"
echo "$VENV_REL/bin/python"

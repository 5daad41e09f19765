#!/usr/bin/env bash
# Build the Pinocchio C++ benchmark (bench/pinocchio/bench.cpp) against the C++
# headers and shared libraries shipped inside the venv's `pin` wheel
# (site-packages/cmeel.prefix/{include,lib}) and Eigen (cmeel.prefix's if it has
# one, else Debian's libeigen3-dev, installed with apt-get when missing).
#
#   bench/pinocchio/build.sh            header-only Pinocchio, g++ -O3 -march=native -DNDEBUG
#                                       -> target/pinocchio-bench/bench
#   bench/pinocchio/build.sh --lib      calls go to the wheel's precompiled libpinocchio_default
#                                       (PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION; no -march=native,
#                                       to keep Eigen's alignment ABI equal to the wheel's)
#                                       -> target/pinocchio-bench/bench-lib
#   bench/pinocchio/build.sh --portable header-only without -march=native -> target/pinocchio-bench/bench-portable
#   --force                             rebuild even if up to date
#
# Needs the venv from `scripts/pyenv.sh --bench` (PYTHON=... overrides its python).
# The binary has an rpath to cmeel.prefix/lib, so it runs without LD_LIBRARY_PATH.
# Prints the binary's path relative to the repo root as its last line.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
OUT_DIR_REL="target/pinocchio-bench"
OUT_DIR="$ROOT/$OUT_DIR_REL"
SRC="$HERE/bench.cpp"

log() { printf 'build: %s\n' "$*" >&2; }
die() { printf 'build: error: %s\n' "$*" >&2; exit 1; }

MODE=header-only
NATIVE=1
FORCE=0
for arg in "$@"; do
    case "$arg" in
        --lib) MODE=instantiated; NATIVE=0 ;;
        --portable) NATIVE=0 ;;
        --force) FORCE=1 ;;
        -h|--help) sed -n '2,19p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) die "unknown argument: $arg" ;;
    esac
done

PY="${PYTHON:-$ROOT/.venv/bin/python}"
[ -x "$PY" ] || die "no venv python at ${PY#"$ROOT/"}; run scripts/pyenv.sh --bench first"

# --- locate cmeel.prefix (Pinocchio, Boost, ... from the `pin` wheel) ----------
PREFIX="$("$PY" - <<'EOF'
import os, sys, sysconfig
seen = []
for p in [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"], *sys.path]:
    c = os.path.join(p, "cmeel.prefix")
    if c not in seen and os.path.isfile(os.path.join(c, "include", "pinocchio", "config.hpp")):
        print(os.path.realpath(c))
        break
    seen.append(c)
else:
    sys.exit(1)
EOF
)" || die "Pinocchio C++ headers not found in the venv (no site-packages/cmeel.prefix/include/pinocchio); run scripts/pyenv.sh --bench"
INC="$PREFIX/include"
LIB="$PREFIX/lib"
PIN_VERSION="$(sed -n 's/^# *define PINOCCHIO_VERSION "\(.*\)"/\1/p' "$INC/pinocchio/config.hpp" | head -1)"
log "Pinocchio $PIN_VERSION in ${PREFIX#"$ROOT/"}"

# --- Eigen -------------------------------------------------------------------
if [ -f "$INC/eigen3/Eigen/Core" ]; then
    EIGEN_INC="$INC/eigen3"
elif [ -f /usr/include/eigen3/Eigen/Core ]; then
    EIGEN_INC=/usr/include/eigen3
else
    command -v apt-get >/dev/null 2>&1 || die "Eigen not found and no apt-get: install Eigen 3.4 headers"
    SUDO=""
    [ "$(id -u)" = 0 ] || SUDO="sudo -n"
    log "Eigen not found; installing Debian's libeigen3-dev"
    $SUDO apt-get update -qq >&2
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libeigen3-dev </dev/null >&2
    [ -f /usr/include/eigen3/Eigen/Core ] || die "libeigen3-dev did not provide /usr/include/eigen3"
    EIGEN_INC=/usr/include/eigen3
fi
EIGEN_VERSION="$(awk '/#define EIGEN_(WORLD|MAJOR|MINOR)_VERSION/ {printf "%s%s", sep, $3; sep="."}' \
    "$EIGEN_INC/Eigen/src/Core/util/Macros.h")"
log "Eigen $EIGEN_VERSION in $EIGEN_INC"

# --- compile definitions Pinocchio's CMake targets would add -------------------
# (pinocchio::pinocchio_headers INTERFACE_COMPILE_DEFINITIONS; Boost.MPL/Fusion limits
# must match what the library was built with). Read them from the installed CMake
# file, falling back to the values of Pinocchio 3.x/4.x.
TARGETS="$LIB/cmake/pinocchio/pinocchioTargets.cmake"
DEFS=""
if [ -f "$TARGETS" ]; then
    DEFS="$(awk '/pinocchio::pinocchio_headers PROPERTIES/ {f=1} f && /INTERFACE_COMPILE_DEFINITIONS/ {
                 sub(/.*INTERFACE_COMPILE_DEFINITIONS *"/, ""); sub(/".*/, ""); print; exit }' "$TARGETS")"
fi
[ -n "$DEFS" ] || DEFS="BOOST_MPL_LIMIT_LIST_SIZE=30;BOOST_MPL_LIMIT_VECTOR_SIZE=30;BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS;BOOST_FUSION_INVOKE_MAX_ARITY=12"
DEF_FLAGS=()
IFS=';' read -r -a _defs <<<"$DEFS"
for d in "${_defs[@]}"; do [ -n "$d" ] && DEF_FLAGS+=("-D$d"); done

CXX="${CXX:-g++}"
OPT_FLAGS=(-std=c++17 -O3 -DNDEBUG)
[ "$NATIVE" = 1 ] && OPT_FLAGS+=(-march=native)
LINK_FLAGS=(-L"$LIB" -Wl,-rpath,"$LIB")
case "$MODE" in
    header-only)
        OUT_NAME=bench
        [ "$NATIVE" = 1 ] || OUT_NAME=bench-portable
        ;;
    instantiated)
        OUT_NAME=bench-lib
        DEF_FLAGS+=(-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION)
        LINK_FLAGS+=(-lpinocchio_default)
        ;;
esac
OUT="$OUT_DIR/$OUT_NAME"
SHOWN_FLAGS="${OPT_FLAGS[*]}"

CMD=("$CXX" "${OPT_FLAGS[@]}" -Wall -Wno-deprecated-declarations -Wno-maybe-uninitialized
     "${DEF_FLAGS[@]}" -DBENCH_FLAGS="\"$SHOWN_FLAGS\"" -DBENCH_MODE="\"$MODE\""
     -isystem "$INC" -isystem "$INC/pinocchio/deprecated" -isystem "$EIGEN_INC"
     "$SRC" -o "$OUT" "${LINK_FLAGS[@]}")

# --- up-to-date check: same command, same source, same library version --------
mkdir -p "$OUT_DIR"
STAMP="$OUT.stamp"
WANT="$( { printf '%s\n' "${CMD[@]}"; "$CXX" --version | head -1; echo "$PIN_VERSION $EIGEN_VERSION"; cat "$SRC"; } | sha256sum | cut -d' ' -f1)"
if [ "$FORCE" = 0 ] && [ -x "$OUT" ] && [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$WANT" ]; then
    log "up to date: $OUT_DIR_REL/$OUT_NAME"
    echo "$OUT_DIR_REL/$OUT_NAME"
    exit 0
fi

LOGF="$OUT.log"
log "compiling bench.cpp -> $OUT_DIR_REL/$OUT_NAME ($CXX ${OPT_FLAGS[*]}, $MODE; takes 2-3 min, log in $OUT_DIR_REL/$OUT_NAME.log)"
START=$SECONDS
rm -f "$STAMP"
if ! "${CMD[@]}" >"$LOGF" 2>&1; then
    grep -m 20 -E 'error|Error' "$LOGF" >&2 || tail -n 40 "$LOGF" >&2
    die "compilation failed; full log in $OUT_DIR_REL/$OUT_NAME.log"
fi
echo "$WANT" >"$STAMP"
# GCC 12 + Eigen 3.4 with AVX-512 print many -Warray-bounds/-Wstringop-overread notes from
# inside Pinocchio/Eigen headers (false positives); keep them out of the way but count them.
NWARN="$(grep -c 'warning:' "$LOGF" || true)"
log "compiled in $((SECONDS - START)) s ($NWARN compiler warnings, see the log)"
echo "$OUT_DIR_REL/$OUT_NAME"

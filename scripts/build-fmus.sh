#!/usr/bin/env bash
# Build the two FMI 2.0 Co-Simulation FMUs of tspvc:
#
#   target/fmu/tspvc_controller.fmu   the TS-PVC controller (modelIdentifier tspvc_controller)
#   target/fmu/panda_plant.fmu        the simulated Panda   (modelIdentifier panda_plant)
#
# Each is a deflate zip of modelDescription.xml (generated from the model's variable table by
# tspvc-fmu-describe), binaries/linux64/<modelIdentifier>.so (the cdylib example target of the same name of
# the tspvc-fmu crate, debug info stripped when `strip` is available), resources/panda.toml (the bundled
# Panda model) and documentation/LICENSE.txt. The unpacked trees stay in target/fmu/<modelIdentifier>/.
#
# Usage: scripts/build-fmus.sh            (honours CARGO_TARGET_DIR; PYTHON picks the zip writer's python3)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

TARGET="${CARGO_TARGET_DIR:-target}"
case "$TARGET" in /*) ;; *) TARGET="$ROOT/$TARGET" ;; esac
OUT="$TARGET/fmu"
PY="${PYTHON:-python3}"
command -v "$PY" >/dev/null 2>&1 || { echo "build-fmus: no $PY (Python 3 writes the zip files)" >&2; exit 1; }

echo "build-fmus: cargo build --release -p tspvc-fmu (examples tspvc_controller, panda_plant; bin tspvc-fmu-describe)"
cargo build --release --locked -p tspvc-fmu \
    --example tspvc_controller --example panda_plant --bin tspvc-fmu-describe

mkdir -p "$OUT"
for ID in tspvc_controller panda_plant; do
    STAGE="$OUT/$ID"
    rm -rf "$STAGE" "$OUT/$ID.fmu"
    mkdir -p "$STAGE/binaries/linux64" "$STAGE/resources" "$STAGE/documentation"
    "$TARGET/release/tspvc-fmu-describe" "$ID" >"$STAGE/modelDescription.xml"
    cp "$TARGET/release/examples/lib$ID.so" "$STAGE/binaries/linux64/$ID.so"
    if command -v strip >/dev/null 2>&1; then
        strip --strip-debug "$STAGE/binaries/linux64/$ID.so"
    fi
    cp controller/models/panda.toml "$STAGE/resources/panda.toml"
    cp fmu/documentation/LICENSE.txt "$STAGE/documentation/LICENSE.txt"
    "$PY" - "$STAGE" "$OUT/$ID.fmu" <<'PYEOF'
import os, sys, zipfile
stage, fmu = sys.argv[1], sys.argv[2]
files = []
for d, dirs, names in os.walk(stage):
    dirs.sort()
    for n in sorted(names):
        p = os.path.join(d, n)
        if os.path.islink(p):
            sys.exit(f"build-fmus: {p} is a symlink; an FMU must not contain symlinks")
        files.append(os.path.relpath(p, stage).replace(os.sep, "/"))
files.sort(key=lambda f: (f != "modelDescription.xml", f))
with zipfile.ZipFile(fmu, "w", compression=zipfile.ZIP_DEFLATED) as z:
    for f in files:
        info = zipfile.ZipInfo(f, date_time=(2020, 1, 1, 0, 0, 0))
        info.compress_type = zipfile.ZIP_DEFLATED
        info.external_attr = (0o755 if f.endswith(".so") else 0o644) << 16
        with open(os.path.join(stage, f), "rb") as src:
            z.writestr(info, src.read())
PYEOF
    echo "build-fmus: $OUT/$ID.fmu ($(du -h "$OUT/$ID.fmu" | cut -f1))"
done

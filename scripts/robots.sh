#!/usr/bin/env bash
# Copies the robot descriptions the examples use out of the Python environment's example-robot-data package
# (installed by scripts/pyenv.sh) into the examples' folders:
#   examples/xarm7/xarm7.urdf   the uFactory xArm 7 (example-robot-data 6.0.0)
# They are not part of the repository (their authors' files); .gitignore lists them.
set -euo pipefail
cd "$(dirname "$0")/.."
py="$(scripts/pyenv.sh | tail -n 1)"
robots="$("$py" - <<'PY'
import site
from pathlib import Path
for sp in site.getsitepackages():
    d = Path(sp) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
    if d.is_dir():
        print(d)
        break
else:
    raise SystemExit("example-robot-data is not installed in the environment (scripts/requirements-test.txt)")
PY
)"
cp "$robots/xarm_description/urdf/xarm7.urdf" examples/xarm7/xarm7.urdf
echo "wrote examples/xarm7/xarm7.urdf (from $robots)"

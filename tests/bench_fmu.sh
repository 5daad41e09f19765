#!/usr/bin/env bash
# The cost of the FMU layer, in one run:
#   1. criterion (tests/benches/fmu_tick.rs): one controller tick in process (Controller::step) beside one
#      tick of tspvc_controller.fmu through its C ABI from Rust (fmi2SetReal of 27 inputs, fmi2DoStep,
#      fmi2GetReal of 7 torques), on the measurements of the study's C3 + PVC run of scenario 1;
#   2. the whole closed-loop run of the circle in process (fmu-reference --time) beside the fmpy
#      co-simulation of controller + plant FMUs (examples/cosim_fmpy.py --time), planning excluded;
# and prints the ratios (also written to target/bench-fmu.md and target/bench-fmu.json).
#
# Usage: tests/bench_fmu.sh [RUNS]     (RUNS of each whole run, default 21)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
RUNS="${1:-21}"
TARGET="${CARGO_TARGET_DIR:-target}"
case "$TARGET" in /*) ;; *) TARGET="$ROOT/$TARGET" ;; esac
OUT="$TARGET/bench-fmu"
mkdir -p "$OUT"

scripts/pyenv.sh >/dev/null
scripts/build-fmus.sh
cargo bench --locked -p tspvc-tests --bench fmu_tick -- --noplot
cargo run --release --locked --quiet -p tspvc-tests --bin fmu-reference -- --time "$RUNS" --out "$OUT/reference.json"
.venv/bin/python examples/cosim_fmpy.py --time "$RUNS" --json "$OUT/cosim.json" >/dev/null

.venv/bin/python - "$TARGET" "$OUT" <<'PYEOF'
import json, platform, sys, datetime
from pathlib import Path
target, out = Path(sys.argv[1]), Path(sys.argv[2])
def est(name):
    p = target / "criterion" / "fmu_tick" / name / "new" / "estimates.json"
    return json.loads(p.read_text())["median"]["point_estimate"]  # ns
tick_in, tick_fmu = est("in_process"), est("fmu_c_abi")
set_in, get_tau = est("fmu_set_27_inputs"), est("fmu_get_7_torques")
ref = json.loads((out / "reference.json").read_text())
cos = json.loads((out / "cosim.json").read_text())
ticks = ref["ticks"]
run_in, run_fmpy = ref["timing"]["median_run_s"], cos["median_loop_s"]
rows = [
    ("controller tick, in process (Controller::step)", f"{tick_in:.0f} ns", ""),
    ("controller tick through the C ABI (set 27 + fmi2DoStep + get 7)", f"{tick_fmu:.0f} ns",
     f"{tick_fmu / tick_in:.3f} x in-process (+{100 * (tick_fmu / tick_in - 1):.1f} %)"),
    ("  of it fmi2SetReal of the 27 inputs", f"{set_in:.0f} ns", ""),
    ("  of it fmi2GetReal of the 7 torques", f"{get_tau:.0f} ns", ""),
    (f"whole circle run in process ({ticks} ticks, controller + plant)", f"{1e3 * run_in:.2f} ms",
     f"{1e6 * run_in / ticks:.2f} us per tick"),
    ("whole circle run, fmpy co-simulation of the two FMUs", f"{1e3 * run_fmpy:.2f} ms",
     f"{run_fmpy / run_in:.1f} x in-process, {1e6 * run_fmpy / ticks:.1f} us per tick"),
    ("  fmpy co-simulation per tick / in-process controller tick", "",
     f"{1e9 * run_fmpy / ticks / tick_in:.1f} x"),
]
w = max(len(r[0]) for r in rows)
lines = [f"FMU layer benchmark ({platform.processor() or platform.machine()}, "
         f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC; criterion medians, "
         f"medians of {ref['timing']['runs']} whole runs)", ""]
lines += [f"{a:<{w}}  {b:>10}  {c}" for a, b, c in rows]
verdict = "met" if tick_fmu <= 1.10 * tick_in else "NOT met"
lines += ["", f"target: the FMU layer adds at most 10 % to the controller tick: {verdict}"]
text = "\n".join(lines)
print(text)
(target / "bench-fmu.md").write_text(text + "\n")
(target / "bench-fmu.json").write_text(json.dumps({
    "tick_in_process_ns": tick_in, "tick_fmu_c_abi_ns": tick_fmu, "set_27_inputs_ns": set_in,
    "get_7_torques_ns": get_tau, "tick_ratio": tick_fmu / tick_in, "ticks": ticks,
    "run_in_process_s": run_in, "run_fmpy_cosim_s": run_fmpy, "run_ratio": run_fmpy / run_in}, indent=2))
PYEOF

#!/usr/bin/env bash
# Planning on the paper's circle: our criterion benchmark (controller/benches/plan.rs) against toppra 0.6.10
# (bench/toppra_bench.py) on the same problem (Panda, lengths × 1.05, N = 1000, collocation, torque limits).
#
#   bench/plan_compare.sh            venv, cargo bench, the toppra timing, then a Markdown table on stdout
#   bench/plan_compare.sh --no-cargo reuse the last criterion results in target/criterion/plan/
#
# Steps: scripts/pyenv.sh; cargo bench -p tspvc-controller --bench plan -- --noplot;
# cargo build --release -p tspvc-app --bin tspvc (the Python script takes its problem from `tspvc plan`);
# .venv/bin/python bench/toppra_bench.py. Criterion medians are read from
# target/criterion/plan/<name>/new/estimates.json. Logs go to stderr, the table to stdout (and to
# target/bench-plan.md).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"
case "$TARGET" in /*) ;; *) TARGET="$ROOT/$TARGET" ;; esac

CARGO=1
for arg in "$@"; do
    case "$arg" in
        --no-cargo) CARGO=0 ;;
        -h|--help) sed -n '2,13p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "plan_compare: error: unknown argument: $arg (try --help)" >&2; exit 2 ;;
    esac
done

log() { printf 'plan_compare: %s\n' "$*" >&2; }

log "python environment"
scripts/pyenv.sh >&2
PY="$ROOT/.venv/bin/python"

if [ "$CARGO" = 1 ]; then
    log "cargo bench -p tspvc-controller --bench plan -- --noplot"
    cargo bench -p tspvc-controller --bench plan -- --noplot >&2
fi
log "cargo build --release -p tspvc-app --bin tspvc"
cargo build --release -p tspvc-app --bin tspvc >&2

TOPPRA_JSON="$TARGET/bench-plan-toppra.json"
log "bench/toppra_bench.py"
"$PY" bench/toppra_bench.py --runs 9 --json "$TOPPRA_JSON" >&2

"$PY" - "$TARGET" "$TOPPRA_JSON" <<'EOF' | tee "$TARGET/bench-plan.md"
import datetime as dt, json, os, platform, sys
from pathlib import Path

target, toppra_json = Path(sys.argv[1]), Path(sys.argv[2])

def median_ns(name):
    f = target / "criterion" / "plan" / name / "new" / "estimates.json"
    if not f.is_file():
        sys.exit(f"plan_compare: error: {f} is missing (run without --no-cargo)")
    return json.loads(f.read_text())["median"]["point_estimate"]

def cpu_model():
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()

ours = {n: median_ns(n) * 1e-6 for n in ("circle_ik_topp", "circle_topp_setup_solve", "circle_topp_solve")}  # ms
tp = json.loads(toppra_json.read_text())
m = tp["meta"]
own, tab = tp["own"], tp["tabulated"]
ms = lambda s: 1e3 * s
rows = [
    ("TOPP setup + solve: toppra `JointTorqueConstraint` + Python inv_dyn vs `circle_topp_setup_solve`",
     ms(own["setup_solve_s"]), ours["circle_topp_setup_solve"]),
    ("TOPP setup + solve: toppra tabulated a, b, c vs `circle_topp_setup_solve`",
     ms(tab["setup_solve_s"]), ours["circle_topp_setup_solve"]),
    ("TOPP solve: toppra `compute_parameterization` (tabulated) vs `circle_topp_solve`",
     ms(tab["solve_s"]), ours["circle_topp_solve"]),
    ("TOPP solve: toppra `compute_parameterization` (own constraint) vs `circle_topp_solve`",
     ms(own["solve_s"]), ours["circle_topp_solve"]),
]
print(f"### Planning the paper's circle: tspvc vs toppra {m['toppra']}")
print()
print(f"Panda, lengths × 1.05, N = {m['N']}, {m['scheme']}, torque limits only; T_ours = {m['T_ours']:.6f} s, "
      f"T_toppra = {tab['T_toppra']:.6f} s.")
print(f"tspvc: criterion medians (`cargo bench -p tspvc-controller --bench plan`); toppra: median of {m['runs']} runs "
      f"(Python {m['python']}, NumPy {m['numpy']}, Seidel solver wrapper).")
print()
print("| comparison | toppra / target [ms] | tspvc [ms] | ratio |")
print("|---|---:|---:|---:|")
for what, ref, me in rows:
    print(f"| {what} | {ref:.3f} | {me:.3f} | toppra / tspvc = {ref / me:.1f} |")
full = ours["circle_ik_topp"]
print(f"| Full plan `circle_ik_topp` (IK 201 samples + spline + coefficients + TOPP) vs the 5 ms target | 5.000 | "
      f"{full:.3f} | tspvc / target = {full / 5.0:.2f} ({'met' if full <= 5.0 else 'MISSED'}) |")
print()
print(f"With its own constraint toppra spends {100 * own['inv_dyn_share']:.0f} % of its setup + solve "
      f"(setup {ms(own['setup_s']):.2f} ms + solve {ms(own['solve_s']):.2f} ms) in the Python inv_dyn callback "
      f"({own['inv_dyn_calls']} calls × {own['inv_dyn_us_per_call']:.1f} µs).")
print()
print(f"Machine: {cpu_model()}, {os.cpu_count()} logical cores, {platform.system()} {platform.release()}; "
      f"date {dt.datetime.now(dt.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}.")
EOF

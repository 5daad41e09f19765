#!/usr/bin/env python3
"""Time toppra 0.6.10 on the problem of our `plan` criterion benchmark (controller/benches/plan.rs): the paper's
circle on the Panda with lengths × 1.05, N = 1000, torque limits only, rest to rest.

The problem comes from `tspvc plan --topp-coefficients` (our grid, our IK samples and our a, b, c tables; the
binary is run here unless --coef is given). Two toppra set-ups are timed, each as "setup" (constructing the
constraint and the `TOPPRA` instance, whose Seidel solver wrapper evaluates the constraint parameters) and
"solve" (`compute_parameterization(0, 0, return_data=True)`):

- own:       `JointTorqueConstraint` with a NumPy/Python inverse dynamics callback (tests/python/tspvc_helpers.py,
             validated against Pinocchio), over `SplineInterpolator(ik_s, ik_q, bc_type="not-a-knot")`;
- tabulated: our a, b, c tables through the tabulated `LinearConstraint` of the tests.

Median of --runs runs (≥ 7) after one warm-up. The share of toppra's time spent in the Python inv_dyn callback
is measured in separate instrumented runs (a timing wrapper around the callback), so the timed runs carry no
instrumentation. Every run's T is checked against ours.

  .venv/bin/python bench/toppra_bench.py [--runs 9] [--scheme collocation] [--coef coef.json] [--json out.json]
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "python"))

import tspvc_helpers as h  # noqa: E402


def load_problem(args) -> dict:
    if args.coef:
        with open(args.coef) as f:
            return json.load(f)
    exe = Path(os.environ.get("TSPVC_BIN", ROOT / "target" / "release" / "tspvc"))
    if not exe.is_file():
        sys.exit(f"toppra_bench: {exe} not found; build it with `cargo build --release -p tspvc-app --bin tspvc`")
    with tempfile.TemporaryDirectory() as d:
        coef = Path(d) / "coef.json"
        subprocess.run(
            [str(exe), "plan", "--scheme", args.scheme, "--grid", str(args.grid), "--topp-coefficients", str(coef)],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        with open(coef) as f:
            return json.load(f)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=9, help="timed runs per case (median; at least 7)")
    ap.add_argument("--scheme", default="collocation", choices=["collocation", "interpolation"])
    ap.add_argument("--grid", type=int, default=1000)
    ap.add_argument("--coef", help="a `tspvc plan --topp-coefficients` file (default: run the binary)")
    ap.add_argument("--json", help="also write the results to this JSON file")
    args = ap.parse_args()
    if args.runs < 7:
        ap.error(f"--runs: at least 7, got {args.runs}")

    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as tc

    coef = load_problem(args)
    scheme = h.scheme_type(coef["scheme"])
    s = np.array(coef["s"])
    ik_s, ik_q = np.array(coef["ik_s"]), np.array(coef["ik_q"])
    tau_lim = np.stack([coef["tau_min"], coef["tau_max"]], axis=1)
    model = h.PandaModel(length_scale=coef["model_length_scale"])
    path = toppra.SplineInterpolator(ik_s, ik_q, bc_type="not-a-knot")
    Tab = h.make_tabulated_constraint_class()
    t_ours = h.traversal_time(s, coef["sdot"])

    calls = [0]
    cb_time = [0.0]

    def timed_inv_dyn(q, qd, qdd):
        t0 = time.perf_counter()
        r = model.inv_dyn(q, qd, qdd)
        cb_time[0] += time.perf_counter() - t0
        calls[0] += 1
        return r

    def make_own(inv_dyn):
        return tc.JointTorqueConstraint(inv_dyn, tau_lim, np.zeros(7), discretization_scheme=scheme)

    def make_tab(_inv_dyn):
        return Tab(s, coef["a"], coef["b"], coef["c"], coef["tau_min"], coef["tau_max"], scheme)

    def one_run(make, inv_dyn):
        t0 = time.perf_counter()
        cons = make(inv_dyn)
        inst = algo.TOPPRA([cons], path, gridpoints=s, solver_wrapper="seidel", parametrizer="ParametrizeConstAccel")
        t1 = time.perf_counter()
        _sdd, sd, _v, _K = inst.compute_parameterization(0, 0, return_data=True)
        t2 = time.perf_counter()
        if inst.problem_data.return_code != algo.ParameterizationReturnCode.Ok:
            raise SystemExit(f"toppra failed: {inst.problem_data.return_code}")
        t = h.traversal_time(s, sd)
        if abs(t - t_ours) > 1e-5 * t_ours:
            raise SystemExit(f"toppra's T = {t} differs from ours {t_ours}")
        return t1 - t0, t2 - t1, t

    results = {}
    for label, make in (("own", make_own), ("tabulated", make_tab)):
        one_run(make, model.inv_dyn)  # warm-up
        setups, solves = [], []
        for _ in range(args.runs):
            a, b, t_toppra = one_run(make, model.inv_dyn)
            setups.append(a)
            solves.append(b)
        totals = [a + b for a, b in zip(setups, solves)]
        results[label] = {
            "setup_s": statistics.median(setups),
            "solve_s": statistics.median(solves),
            "setup_solve_s": statistics.median(totals),
            "T_toppra": t_toppra,
        }

    # Instrumented runs: the share of the inv_dyn callback in toppra's setup + solve.
    shares, per_call = [], []
    for _ in range(args.runs):
        calls[0], cb_time[0] = 0, 0.0
        a, b, _t = one_run(make_own, timed_inv_dyn)
        shares.append(cb_time[0] / (a + b))
        per_call.append(cb_time[0] / calls[0])
    n_calls = calls[0]
    results["own"]["inv_dyn_share"] = statistics.median(shares)
    results["own"]["inv_dyn_calls"] = n_calls
    results["own"]["inv_dyn_us_per_call"] = 1e6 * statistics.median(per_call)

    meta = {
        "toppra": importlib.metadata.version("toppra"),
        "numpy": np.__version__,
        "python": platform.python_version(),
        "scheme": coef["scheme"],
        "N": len(s) - 1,
        "runs": args.runs,
        "T_ours": t_ours,
    }
    print(
        f"toppra {meta['toppra']} (Python {meta['python']}, NumPy {meta['numpy']}): Panda circle, lengths × "
        f"{coef['model_length_scale']}, N = {meta['N']}, {coef['scheme']}, median of {args.runs} runs"
    )
    print(f"  T_ours = {t_ours:.9f} s")
    for label in ("own", "tabulated"):
        r = results[label]
        print(
            f"  {label:9s}: setup {1e3 * r['setup_s']:8.3f} ms, compute_parameterization {1e3 * r['solve_s']:8.3f} ms, "
            f"total {1e3 * r['setup_solve_s']:8.3f} ms, T = {r['T_toppra']:.9f} s"
        )
    r = results["own"]
    print(
        f"  inv_dyn callback: {r['inv_dyn_calls']} calls, {r['inv_dyn_us_per_call']:.1f} µs each, "
        f"{100 * r['inv_dyn_share']:.1f} % of toppra's setup + solve (own constraint)"
    )
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"meta": meta, **results}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())

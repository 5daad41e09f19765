#!/usr/bin/env python3
"""Compare the project's criterion benchmarks with Pinocchio's C++ functions on the same model.

Steps:
  1. unless --no-cargo: cargo bench -p tspvc-controller --bench model -- --noplot
  2. bench/pinocchio/build.sh (header-only Pinocchio, g++ -O3 -march=native; --pinocchio-lib for the
     wheel's precompiled library), bench/pinocchio/export_model.py (model + golden states -> text),
     then the C++ bench, which checks its model against the golden values before timing
  3. reads criterion's target/criterion/<group>/<name>/new/estimates.json (median.point_estimate, ns)
  4. prints a Markdown table (function | tspvc (ns) | Pinocchio (ns) | ratio tspvc/Pinocchio) with
     the machine and the date, and writes the same as JSON (default target/bench-<group>.json)

Names: --names takes a comma list; an entry "rust=pin" pairs criterion benchmark "rust" with
Pinocchio result "pin", e.g. for the controller tick:
    bench/compare.py --group tick --bench tick --names tick=tick_terms
(--group '' reads target/criterion/<name>/new/estimates.json, for benchmarks outside a group).

Run it with the venv python (bench/run.sh does: scripts/pyenv.sh --bench, then this script).
All paths are relative to the repository root, found from this file's location.
"""
import argparse
import datetime as dt
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_NAMES = "fk,jacobian,jdot_qdot,rnea,nonlinear,gravity,crba,forward_dynamics"


def log(msg):
    print(f"compare: {msg}", file=sys.stderr, flush=True)


def rel(p):
    try:
        return os.path.relpath(p, ROOT)
    except ValueError:
        return str(p)


def run(cmd, **kw):
    log("$ " + " ".join(rel(c) if isinstance(c, Path) else str(c) for c in cmd))
    return subprocess.run([str(c) for c in cmd], cwd=ROOT, **kw)


def parse_names(spec):
    pairs = []
    for item in spec.split(","):
        item = item.strip()
        if not item:
            continue
        rust, _, pin = item.partition("=")
        pairs.append((rust.strip(), (pin or rust).strip()))
    if not pairs:
        raise SystemExit("compare: error: --names is empty")
    return pairs


def default_model():
    for cand in (ROOT / "controller/models/panda.toml",):
        if cand.exists():
            return cand
    return ROOT / "controller/models/panda.toml"


def criterion_estimate(group, name):
    """Median point estimate in ns, or (None, reason)."""
    base = ROOT / "target" / "criterion"
    path = (base / group / name if group else base / name) / "new" / "estimates.json"
    if not path.exists():
        return None, f"no {rel(path)}"
    try:
        est = json.loads(path.read_text())
        return float(est["median"]["point_estimate"]), rel(path)
    except (ValueError, KeyError, TypeError) as e:
        return None, f"unreadable {rel(path)}: {e!r}"


def cpu_model():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def pinocchio_results(args, pin_names):
    if args.pinocchio_json:
        log(f"reading Pinocchio results from {rel(args.pinocchio_json)}")
        return json.loads(args.pinocchio_json.read_text())
    build = [ROOT / "bench/pinocchio/build.sh"] + (["--lib"] if args.pinocchio_lib else [])
    r = run(build, stdout=subprocess.PIPE, text=True)
    if r.returncode != 0:
        raise SystemExit(f"compare: error: bench/pinocchio/build.sh failed ({r.returncode})")
    exe = ROOT / r.stdout.strip().splitlines()[-1]
    inp = ROOT / "target/pinocchio-bench/panda_input.txt"
    r = run([Path(sys.executable), ROOT / "bench/pinocchio/export_model.py", args.model,
             "--golden", args.golden, "-o", inp])
    if r.returncode != 0:
        raise SystemExit(f"compare: error: export_model.py failed ({r.returncode})")
    cmd = [exe, inp, "--only", ",".join(pin_names)] + (["--quick"] if args.quick else [])
    r = run(cmd, stdout=subprocess.PIPE, text=True)
    if r.returncode != 0:
        raise SystemExit(f"compare: error: the Pinocchio bench failed ({r.returncode}); "
                         "exit 2 means its model does not match the golden values")
    return json.loads(r.stdout)


def fmt_ns(v):
    return "missing" if v is None else (f"{v:.1f}" if v < 1e4 else f"{v:.0f}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--no-cargo", action="store_true", help="do not run cargo bench; use the criterion files present")
    ap.add_argument("--names", default=DEFAULT_NAMES, help=f"comma list of names or rust=pinocchio pairs (default {DEFAULT_NAMES})")
    ap.add_argument("--group", default="model", help="criterion group directory under target/criterion (default model; '' for none)")
    ap.add_argument("--package", default="tspvc-controller", help="cargo package (default tspvc-controller)")
    ap.add_argument("--bench", default=None, help="cargo bench target (default: the group name, or 'model')")
    ap.add_argument("--model", type=Path, default=None,
                    help="model file for the Pinocchio side (default controller/models/panda.toml; the shared panda.json layout works too)")
    ap.add_argument("--golden", type=Path, default=ROOT / "tests/data/panda_golden.json", help="golden states JSON")
    ap.add_argument("--pinocchio-lib", action="store_true", help="use the wheel's precompiled libpinocchio_default (build.sh --lib)")
    ap.add_argument("--pinocchio-json", help="reuse a saved Pinocchio bench JSON instead of building and running it")
    ap.add_argument("--quick", action="store_true", help="short Pinocchio timing (smoke test, noisy)")
    ap.add_argument("--json-out", type=Path, default=None, help="JSON output (default target/bench-<group>.json in the repo)")
    args = ap.parse_args(argv)

    pairs = parse_names(args.names)
    group = args.group.strip("/")
    bench_target = args.bench or group or "model"
    # User-given relative paths: from the current directory if they exist there, else from the repo root.
    fix = lambda p: p if p is None or p.is_absolute() else (p.resolve() if p.exists() else ROOT / p)
    args.model = fix(args.model) or default_model()
    args.golden = fix(args.golden)
    args.pinocchio_json = fix(Path(args.pinocchio_json)) if args.pinocchio_json else None
    # An explicit --json-out is taken from the current directory, like any output path.
    json_out = args.json_out.resolve() if args.json_out else ROOT / "target" / f"bench-{group or 'criterion'}.json"
    notes = []

    if not args.no_cargo:
        r = run(["cargo", "bench", "-p", args.package, "--bench", bench_target, "--", "--noplot"])
        if r.returncode != 0:
            raise SystemExit(f"compare: error: cargo bench failed ({r.returncode})")

    pin = pinocchio_results(args, sorted({p for _, p in pairs}))
    pin_ns = pin.get("results_ns", {})

    rows = []
    for rust, pname in pairs:
        t, where = criterion_estimate(group, rust)
        if t is None:
            notes.append(f"tspvc `{rust}`: missing ({where})")
        p = pin_ns.get(pname)
        if p is None:
            notes.append(f"Pinocchio `{pname}`: missing (not in the bench output)")
        ratio = t / p if (t is not None and p) else None
        label = rust if rust == pname else f"{rust} (vs {pname})"
        rows.append({"function": label, "tspvc_name": rust, "pinocchio_name": pname,
                     "tspvc_ns": t, "pinocchio_ns": p, "ratio": ratio,
                     "tspvc_source": where if t is not None else None})

    machine = {"cpu": cpu_model(), "cores": os.cpu_count(), "os": platform.platform()}
    date = dt.datetime.now(dt.timezone.utc).replace(microsecond=0).isoformat()
    pin_info = {k: pin.get(k) for k in ("pinocchio_version", "eigen_version", "compiler", "flags", "mode", "method", "model")}

    lines = [
        f"## tspvc vs Pinocchio ({group or 'criterion'})",
        "",
        "| function | tspvc (ns) | Pinocchio (ns) | ratio tspvc/Pinocchio |",
        "|---|---:|---:|---:|",
    ]
    for r in rows:
        ratio = "—" if r["ratio"] is None else f"{r['ratio']:.2f}"
        lines.append(f"| {r['function']} | {fmt_ns(r['tspvc_ns'])} | {fmt_ns(r['pinocchio_ns'])} | {ratio} |")
    lines += [
        "",
        f"- Machine: {machine['cpu']}, {machine['cores']} cores ({machine['os']})",
        f"- Date: {date}",
        f"- Pinocchio {pin_info['pinocchio_version']} ({pin_info['mode']}, {pin_info['compiler']}, "
        f"{pin_info['flags']}, Eigen {pin_info['eigen_version']}); {pin_info['method']}; "
        f"golden check passed: {pin.get('check', {}).get('passed')}",
        f"- tspvc: criterion median (`target/criterion/{group + '/' if group else ''}<name>/new/estimates.json`)"
        + (", cargo bench not run (--no-cargo)" if args.no_cargo else ""),
    ]
    lines += [f"- Note: {n}" for n in notes]
    print("\n".join(lines))

    out = {"date": date, "machine": machine, "group": group, "cargo_run": not args.no_cargo,
           "model_file": rel(args.model), "pinocchio": pin_info, "pinocchio_check": pin.get("check"),
           "rows": rows, "notes": notes, "pinocchio_results_ns": pin_ns,
           "pinocchio_results_ns_min": pin.get("results_ns_min"),
           "pinocchio_results_ns_p25": pin.get("results_ns_p25"),
           "pinocchio_results_ns_p75": pin.get("results_ns_p75")}
    json_out.parent.mkdir(parents=True, exist_ok=True)
    json_out.write_text(json.dumps(out, indent=2) + "\n")
    log(f"wrote {rel(json_out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

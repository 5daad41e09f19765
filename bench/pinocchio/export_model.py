#!/usr/bin/env python3
"""Write the plain-text input of the Pinocchio C++ benchmark (bench/pinocchio/bench.cpp).

Reads a Panda model file in the shared panda.json format (kinematics.dh rows,
kinematics.flange, kinematics.tcp, dynamics.links, dynamics.gravity) and the
golden reference states (tests/data/panda_golden.json: cases with q, qd, qdd and
the Pinocchio-computed values used to check that the C++ model is the golden one),
and writes one whitespace-separated text file that bench.cpp parses with plain
stream extraction (no JSON library needed on the C++ side).

Usage (paths relative to the repository root, which is found from this file):
    python bench/pinocchio/export_model.py [MODEL_JSON] [--golden GOLDEN_JSON] [-o OUT_TXT]

MODEL defaults to controller/models/panda.toml (the project model file; a JSON file in
the shared panda.json layout also works). OUT_TXT defaults to
target/pinocchio-bench/panda_input.txt. Only the standard library is used.

File format (version 1), one record per line, a keyword first, numbers in
shortest round-trip repr so the C++ side reads back the exact doubles:
    tspvc-pinocchio-bench-input 1
    gravity gx gy gz
    njoints N
    joint i a d alpha theta_offset mass cx cy cz Ixx Ixy Ixz Iyy Iyz Izz   (N lines)
    flange a d alpha theta
    tcp tx ty tz
    ncases K
    then per case: "case k name" followed by the lines
    q (N) / qd (N) / qdd (N) / tau_rnea (N) / n (N) / g (N) / qdd_aba0 (N) /
    M (N*N row-major) / T_flange (16 row-major) / T_tcp (16 row-major) /
    J_tcp (6*N row-major) / Jdot_qd_tcp (6)
    end
"""
import argparse
import hashlib
import json
import math
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_MODEL = Path("controller/models/panda.toml")
DEFAULT_GOLDEN = Path("tests/data/panda_golden.json")
DEFAULT_OUT = Path("target/pinocchio-bench/panda_input.txt")
FORMAT_VERSION = 1


def rel(p: Path) -> str:
    """Path for messages: relative to the repo root when possible."""
    try:
        return os.path.relpath(p, ROOT)
    except ValueError:
        return str(p)


def resolve(p: Path) -> Path:
    """Relative paths are taken from the repo root (not the caller's cwd) unless they exist from cwd."""
    if p.is_absolute() or p.exists():
        return p
    return ROOT / p


def num(x) -> str:
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"non-finite number {x!r}")
    return repr(x)


def nums(xs) -> str:
    return " ".join(num(x) for x in xs)


def flat(m, rows, cols, what):
    if len(m) != rows or any(len(r) != cols for r in m):
        raise ValueError(f"{what}: expected {rows}x{cols}")
    return [v for r in m for v in r]


def vec(v, n, what):
    if len(v) != n:
        raise ValueError(f"{what}: expected {n} values, got {len(v)}")
    return v


def from_toml(text: str) -> dict:
    """The project's TOML model file (controller/models/panda.toml) in the JSON layout used below."""
    import tomllib

    t = tomllib.loads(text)
    joints = t["joint"]
    return {
        "kinematics": {
            "dh": [{"joint": i + 1, "a": j["a"], "d": j["d"], "alpha": j["alpha"],
                    "theta_offset": j.get("theta_offset", 0.0)} for i, j in enumerate(joints)],
            "flange": {"a": t["flange"]["a"], "d": t["flange"]["d"], "alpha": t["flange"]["alpha"],
                       "theta": t["flange"].get("theta_offset", 0.0)},
            "tcp": {"translation": [0.0, 0.0, t["tcp_offset"]], "rotation": "identity"},
        },
        "dynamics": {
            "gravity": t["gravity"],
            "links": [{"link": i + 1, "mass": j["mass"], "com": j["com"], "inertia_com": j["inertia"]}
                      for i, j in enumerate(joints)],
        },
    }


def export(model_path: Path, golden_path: Path) -> str:
    model_bytes = model_path.read_bytes()
    if model_path.suffix == ".toml":
        model = from_toml(model_bytes.decode())
    else:
        model = json.loads(model_bytes)
    kin = model["kinematics"]
    dyn = model["dynamics"]
    dh = kin["dh"]
    links = dyn["links"]
    n = len(dh)
    if len(links) != n:
        raise ValueError(f"{len(dh)} DH rows but {len(links)} dynamics links")

    out = [f"tspvc-pinocchio-bench-input {FORMAT_VERSION}"]
    out.append("gravity " + nums(vec(dyn["gravity"], 3, "gravity")))
    out.append(f"njoints {n}")
    for i, (row, link) in enumerate(zip(dh, links), start=1):
        if row.get("joint", i) != i or link.get("link", i) != i:
            raise ValueError(f"joint/link {i} out of order")
        I = link["inertia_com"]
        vals = [row["a"], row["d"], row["alpha"], row.get("theta_offset", 0.0), link["mass"],
                *vec(link["com"], 3, f"link {i} com"),
                I["xx"], I["xy"], I["xz"], I["yy"], I["yz"], I["zz"]]
        out.append(f"joint {i} " + nums(vals))
    fl = kin["flange"]
    out.append("flange " + nums([fl.get("a", 0.0), fl["d"], fl.get("alpha", 0.0), fl.get("theta", 0.0)]))
    tcp = kin["tcp"]
    rot = tcp.get("rotation", "identity")
    if not (isinstance(rot, str) and "identity" in rot.lower()):
        raise ValueError(f"only a pure-translation TCP is supported, got rotation {rot!r}")
    out.append("tcp " + nums(vec(tcp["translation"], 3, "tcp translation")))

    golden = json.loads(golden_path.read_text())
    want_sha = golden.get("model_file", {}).get("sha256")
    have_sha = hashlib.sha256(model_bytes).hexdigest()
    # The golden file names the shared JSON it was computed from; our TOML carries the same numbers, and the
    # C++ side checks every golden value to 1e-9 before timing anyway.
    if want_sha and want_sha != have_sha and model_path.suffix != ".toml":
        print(f"export_model: warning: {rel(model_path)} sha256 {have_sha[:12]}... differs from the "
              f"model the golden file was computed from ({want_sha[:12]}...); the C++ check may fail",
              file=sys.stderr)
    cases = golden["cases"]
    out.append(f"ncases {len(cases)}")
    for k, c in enumerate(cases):
        name = str(c.get("name", f"case{k}")).replace(" ", "_") or f"case{k}"
        out.append(f"case {k} {name}")
        for key, label in [("q", "q"), ("qd", "qd"), ("qdd", "qdd"), ("tau_rnea", "tau_rnea"),
                           ("n", "n"), ("g", "g"), ("qdd_aba_zero_torque", "qdd_aba0")]:
            out.append(label + " " + nums(vec(c[key], n, f"case {k} {key}")))
        out.append("M " + nums(flat(c["M"], n, n, f"case {k} M")))
        out.append("T_flange " + nums(flat(c["T_flange"], 4, 4, f"case {k} T_flange")))
        out.append("T_tcp " + nums(flat(c["T_tcp"], 4, 4, f"case {k} T_tcp")))
        out.append("J_tcp " + nums(flat(c["J_tcp"], 6, n, f"case {k} J_tcp")))
        out.append("Jdot_qd_tcp " + nums(vec(c["Jdot_qd_tcp"], 6, f"case {k} Jdot_qd_tcp")))
    out.append("end")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model", nargs="?", type=Path, default=None,
                    help=f"model JSON (default {DEFAULT_MODEL}, relative to the repo root)")
    ap.add_argument("--golden", type=Path, default=DEFAULT_GOLDEN,
                    help=f"golden states JSON (default {DEFAULT_GOLDEN})")
    ap.add_argument("-o", "--out", type=Path, default=DEFAULT_OUT,
                    help=f"output text file (default {DEFAULT_OUT}); '-' for stdout")
    a = ap.parse_args(argv)

    if a.model is None:
        model_path = ROOT / DEFAULT_MODEL
        if not model_path.exists():
            print(f"export_model: error: no model file given and {DEFAULT_MODEL} does not exist; "
                  f"pass one (a JSON file of the Panda's parameters)", file=sys.stderr)
            return 2
    else:
        model_path = resolve(a.model)
    golden_path = resolve(a.golden)
    for p in (model_path, golden_path):
        if not p.exists():
            print(f"export_model: error: {rel(p)} not found", file=sys.stderr)
            return 2

    try:
        text = export(model_path, golden_path)
    except (KeyError, ValueError, TypeError) as e:
        print(f"export_model: error: bad input: {e!r}", file=sys.stderr)
        return 2

    if str(a.out) == "-":
        sys.stdout.write(text)
    else:
        out = a.out if a.out.is_absolute() else ROOT / a.out
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_suffix(out.suffix + ".tmp")
        tmp.write_text(text)
        tmp.replace(out)
        print(f"export_model: wrote {rel(out)} ({rel(model_path)} + {rel(golden_path)})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

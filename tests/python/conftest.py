"""Fixtures of the Python cross-checks (run from the repo root: `.venv/bin/python -m pytest -q tests/python`,
after `cargo build --release -p tspvc-app --bin tspvc`).

Nothing is skipped: a missing binary, a missing Python package or a missing toppra dump is a test failure
with a message saying what to run.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:  # the helpers module, whatever pytest's import mode
    sys.path.insert(0, str(HERE))

BUILD_HINT = "cargo build --release -p tspvc-app --bin tspvc"
FMU_IDS = ("tspvc_controller", "panda_plant")
DUMP_HINT = "cargo test --release -p tspvc-controller --test topp_arm"
SCHEMES = ("collocation", "interpolation")


def _target_dir(root: Path) -> Path:
    t = os.environ.get("CARGO_TARGET_DIR")
    if t:
        p = Path(t)
        return p if p.is_absolute() else root / p
    return root / "target"


def _newer_sources(exe: Path) -> str | None:
    """The first source file listed in cargo's dep-info next to the binary (<exe>.d) that is newer than the
    binary, or None."""
    dep = exe.with_name(exe.name + ".d")
    if not dep.is_file():
        return None
    text = dep.read_text().replace("\\\n", " ")
    _, _, deps = text.partition(": ")
    built = exe.stat().st_mtime
    for tok in deps.replace("\\ ", "\0").split():
        p = Path(tok.replace("\0", " "))
        if p.is_file() and p.stat().st_mtime > built:
            return str(p)
    return None


@pytest.fixture(scope="session")
def repo_root() -> Path:
    root = HERE.parents[1]
    for must in ("Cargo.toml", "controller/models/panda.toml", "tests/data/panda_golden.json"):
        if not (root / must).is_file():
            pytest.fail(f"repo root {root} does not look like the tspvc workspace: {must} is missing")
    return root


@pytest.fixture(scope="session")
def fmus(repo_root: Path) -> dict:
    """{modelIdentifier: path of the .fmu}; runs scripts/build-fmus.sh when one is missing."""
    paths = {i: _target_dir(repo_root) / "fmu" / f"{i}.fmu" for i in FMU_IDS}
    if not all(p.is_file() for p in paths.values()):
        r = subprocess.run(["bash", "scripts/build-fmus.sh"], cwd=repo_root, capture_output=True,
                           text=True, timeout=3600)
        if r.returncode != 0:
            pytest.fail(f"scripts/build-fmus.sh failed:\n{r.stderr[-4000:]}", pytrace=False)
    missing = [str(p) for p in paths.values() if not p.is_file()]
    if missing:
        pytest.fail(f"{missing} missing after scripts/build-fmus.sh", pytrace=False)
    return paths


@pytest.fixture(scope="session")
def tspvc_bin(repo_root: Path) -> Path:
    """The release `tspvc` binary (or $TSPVC_BIN). Missing: a failure, never a skip."""
    env = os.environ.get("TSPVC_BIN")
    exe = Path(env) if env else _target_dir(repo_root) / "release" / "tspvc"
    if not (exe.is_file() and os.access(exe, os.X_OK)):
        pytest.fail(
            f"the tspvc binary was not found at {exe}; build it first with `{BUILD_HINT}` "
            "(or point TSPVC_BIN at one)",
            pytrace=False,
        )
    stale = _newer_sources(exe)
    if stale:
        warnings.warn(
            f"{exe} is older than {stale} (a source it is built from); rebuild with `{BUILD_HINT}`",
            stacklevel=1,
        )
    return exe


@pytest.fixture(scope="session")
def run_tspvc(tspvc_bin: Path, repo_root: Path):
    """run_tspvc(*args, cwd=None) -> CompletedProcess (text, captured, 120 s timeout)."""

    def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
        return subprocess.run(
            [str(tspvc_bin), *map(str, args)],
            cwd=str(cwd or repo_root),
            capture_output=True,
            text=True,
            timeout=120,
        )

    return run


@pytest.fixture(scope="session")
def circle_plans(run_tspvc, tmp_path_factory) -> dict:
    """`tspvc plan --scheme S --out plan.json --topp-coefficients coef.json` on the paper's circle (defaults:
    Panda with lengths × 1.05, N = 1000, 201 IK samples) for both schemes:
    {scheme: {"plan": ..., "coef": ..., "dir": Path, "stdout": str}}."""
    out = {}
    for scheme in SCHEMES:
        d = tmp_path_factory.mktemp(f"plan_{scheme}")
        r = run_tspvc(
            "plan",
            "--scheme",
            scheme,
            "--out",
            d / "plan.json",
            "--topp-coefficients",
            d / "coef.json",
        )
        if r.returncode != 0:
            pytest.fail(
                f"tspvc plan --scheme {scheme} failed (exit {r.returncode}):\n{r.stderr}",
                pytrace=False,
            )
        with open(d / "plan.json") as f:
            plan = json.load(f)
        with open(d / "coef.json") as f:
            coef = json.load(f)
        out[scheme] = {"plan": plan, "coef": coef, "dir": d, "stdout": r.stdout}
    return out


@pytest.fixture(scope="session")
def toppra_dump_dir(repo_root: Path) -> Path:
    """<target>/tmp/topp_toppra with the controller tests' 2-dof dumps; produced with `cargo test` when
    missing (a failure if that does not work)."""
    d = _target_dir(repo_root) / "tmp" / "topp_toppra"
    names = [f"two_link_{s}_{n}.json" for s in SCHEMES for n in (100, 500, 1000)] + [
        f"double_integrator_{s}_100.json" for s in SCHEMES
    ]
    if not all((d / n).is_file() for n in names):
        cmd = DUMP_HINT.split() + ["problems_and_profiles_are_dumped"]
        r = subprocess.run(cmd, cwd=str(repo_root), capture_output=True, text=True, timeout=3600)
        if r.returncode != 0:
            pytest.fail(
                f"the toppra dumps are missing in {d} and `{' '.join(cmd)}` failed:\n{r.stderr[-4000:]}",
                pytrace=False,
            )
    missing = [n for n in names if not (d / n).is_file()]
    if missing:
        pytest.fail(f"{d} lacks {missing} even after `{DUMP_HINT}`", pytrace=False)
    return d


@pytest.fixture(scope="session")
def toppra_module():
    """toppra, pinned at 0.6.10 by scripts/requirements-test.txt; its absence is a failure."""
    try:
        import toppra
    except ImportError as e:  # pragma: no cover - environment problem
        pytest.fail(f"toppra is not importable ({e}); run scripts/pyenv.sh", pytrace=False)
    return toppra

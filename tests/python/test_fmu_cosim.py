"""fmpy co-simulates tspvc_controller.fmu against panda_plant.fmu (examples/cosim_fmpy.py) and must
reproduce the in-process run of the study — Controller 3 + PVC, scenario 1 — within 1e-9 N m on every
torque sample, with the same metrics. The reference comes from `tspvc_plant_sim::run::run` through the Rust
binary `fmu-reference` of the tests crate (the one `cargo test --workspace --release` built, or built and run
here with cargo when it is missing or older than a source).

Also through fmpy: bad use returns fmi2Error with the reason logged and the Python host survives, and
two instances in one process stepped alternately equal one at a time.
"""

from __future__ import annotations

import ctypes
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

TOL = 1e-9


@pytest.fixture(scope="session")
def reference(repo_root: Path, tmp_path_factory) -> dict:
    """The in-process run: `cargo run --release -p tspvc-tests --bin fmu-reference -- --out ref.json`."""
    out = tmp_path_factory.mktemp("fmu_reference") / "reference.json"
    # `cargo test --workspace --release` (scripts/test.sh) has built the binary with the workspace's feature
    # set; `cargo run -p tspvc-tests` would resolve the features of that package alone and rebuild the
    # dependencies (minutes on a fresh clone). Use the built one unless a source is newer than it.
    from conftest import _newer_sources, _target_dir  # the dep-info check of the tspvc binary fixture

    exe = _target_dir(repo_root) / "release" / "fmu-reference"
    if exe.is_file() and os.access(exe, os.X_OK) and _newer_sources(exe) is None:
        cmd = [str(exe), "--out", str(out)]
    else:
        cmd = ["cargo", "run", "--release", "--locked", "--quiet", "-p", "tspvc-tests", "--bin",
               "fmu-reference", "--", "--out", str(out)]
    r = subprocess.run(cmd, cwd=repo_root, capture_output=True, text=True, timeout=3600)
    if r.returncode != 0:
        pytest.fail(f"`{' '.join(cmd)}` failed:\n{r.stderr[-4000:]}", pytrace=False)
    return json.loads(out.read_text())


@pytest.fixture(scope="session")
def cosim(repo_root: Path):
    """The example script as a module."""
    path = repo_root / "examples" / "cosim_fmpy.py"
    spec = importlib.util.spec_from_file_location("cosim_fmpy", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="session")
def fmpy_run(cosim, fmus) -> dict:
    return cosim.cosimulate(fmus["tspvc_controller"], fmus["panda_plant"])


def test_fmpy_cosimulation_reproduces_the_in_process_run(fmpy_run, reference):
    want = np.array(reference["tau"])
    got = fmpy_run["tau"]
    assert got.shape == want.shape, f"{got.shape[0]} co-simulation ticks, {want.shape[0]} in-process"
    d = float(np.max(np.abs(got - want)))
    print(f"fmpy co-simulation, {want.shape[0]} ticks: max |tau_fmu - tau_in_process| = {d:.3e} N m")
    assert d <= TOL, f"max torque difference {d:.3e} N m > {TOL:g}"
    assert fmpy_run["phase"].tolist() == reference["phase"]
    assert fmpy_run["q_start"].tolist() == reference["q_start"]
    assert fmpy_run["t_nom"] == reference["t_nom"]


def test_the_metrics_are_the_in_process_runs(cosim, fmpy_run, reference):
    m, r = cosim.metrics(fmpy_run), reference["metrics"]
    assert m["completed"] and r["completed"]
    for k in ["T", "dP", "rmse_pos_mm", "emax_pos_mm", "rmse_angle_rad", "emax_angle_rad", "min_gamma"]:
        assert m[k] == pytest.approx(r[k], rel=1e-9, abs=1e-12), k
    for k in ["torque_violation_ticks", "ticks", "settle_ticks"]:
        assert m[k] == r[k], k


def test_the_example_script_prints_the_metrics(repo_root, fmus, reference, tmp_path):
    out = tmp_path / "run.json"
    r = subprocess.run(
        [sys.executable, str(repo_root / "examples" / "cosim_fmpy.py"), "--controller-fmu",
         str(fmus["tspvc_controller"]), "--plant-fmu", str(fmus["panda_plant"]), "--json", str(out)],
        capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    for word in ["T = ", "dP = ", "RMSE = ", "e_max = ", "torque-violation ticks: "]:
        assert word in r.stdout
    doc = json.loads(out.read_text())
    assert doc["ticks"] == reference["ticks"]
    assert doc["metrics"]["torque_violation_ticks"] == reference["metrics"]["torque_violation_ticks"]


# --- bad use through fmpy -----------------------------------------------------------------------------


class Recorder:
    """fmi2CallbackFunctions whose logger (behind fmpy's vsnprintf proxy) keeps every message."""

    def __init__(self):
        from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
        from fmpy.logging import addLoggerProxy

        self.messages: list[tuple[int, str, str]] = []

        def log(env, name, status, category, message):
            self.messages.append((status, (category or b"").decode(), (message or b"").decode()))

        self._fn = fmi2CallbackLoggerTYPE(log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._fn
        addLoggerProxy(ctypes.byref(self.callbacks))

    def errors(self) -> list[str]:
        return [m for s, _, m in self.messages if s == 3]


def _slave(cosim, fmus, ident="tspvc_controller", guid=None, name="c"):
    from fmpy.fmi2 import FMU2Slave

    f = cosim.Fmu(fmus[ident])
    return f, FMU2Slave(guid=guid or f.md.guid, unzipDirectory=f.unzipdir,
                        modelIdentifier=f.md.coSimulation.modelIdentifier, instanceName=name)


def test_bad_use_returns_fmi2error_with_the_reason_and_the_host_survives(cosim, fmus):
    from fmpy.fmi1 import FMICallException

    rec = Recorder()
    f, s = _slave(cosim, fmus, guid="{00000000-0000-0000-0000-000000000000}")
    with pytest.raises(Exception, match="Failed to instantiate"):
        s.instantiate(callbacks=rec.callbacks)
    assert any("wrong GUID" in e for e in rec.errors()), rec.messages
    s.freeLibrary()

    rec = Recorder()
    f, s = _slave(cosim, fmus)
    s.instantiate(callbacks=rec.callbacks)
    with pytest.raises(FMICallException, match="status 3"):
        s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    assert "fmi2DoStep: not allowed in state Instantiated" in rec.errors()[-1]
    # In the Error state only what the standard allows is accepted ...
    with pytest.raises(FMICallException):
        s.setupExperiment(startTime=0.0)
    assert "not allowed in state Error" in rec.errors()[-1]
    # ... and fmi2Reset brings the instance back.
    s.reset()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    with pytest.raises(FMICallException):
        s.doStep(currentCommunicationPoint=0.0, communicationStepSize=2e-3)
    assert "differs from the control interval dt = 0.001" in rec.errors()[-1]
    s.reset()
    with pytest.raises(FMICallException):
        s.setReal([f.vr("q[1]")], [float("nan")])
    assert "not a finite number" in rec.errors()[-1]
    s.reset()
    with pytest.raises(FMICallException):
        s.setInteger([f.vr("controller")], [7])
    assert "unknown controller 7" in rec.errors()[-1]
    s.reset()
    with pytest.raises(FMICallException):
        s.getReal([99999])
    s.reset()
    s.setReal([f.vr("circle_radius")], [2.0])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    with pytest.raises(FMICallException):
        s.exitInitializationMode()
    assert "planning failed" in rec.errors()[-1]
    s.freeInstance()


def test_two_instances_stepped_alternately_equal_one_at_a_time(cosim, fmus, fmpy_run):
    """Two controller + plant pairs on one unpacked FMU each, interleaved tick by tick."""
    cf, pf = cosim.Fmu(fmus["tspvc_controller"]), cosim.Fmu(fmus["panda_plant"])
    pairs = []
    for k in range(2):
        from fmpy.fmi2 import FMU2Slave

        c = FMU2Slave(guid=cf.md.guid, unzipDirectory=cf.unzipdir, modelIdentifier="tspvc_controller",
                      instanceName=f"c{k}")
        p = FMU2Slave(guid=pf.md.guid, unzipDirectory=pf.unzipdir, modelIdentifier="panda_plant",
                      instanceName=f"p{k}")
        c.instantiate()
        c.setupExperiment(startTime=0.0)
        c.enterInitializationMode()
        c.exitInitializationMode()
        p.instantiate()
        p.setupExperiment(startTime=0.0)
        p.setReal(pf.vrs("q0", 7), c.getReal(cf.vrs("q_start", 7)))
        p.enterInitializationMode()
        p.exitInitializationMode()
        pairs.append((c, p))
    y_vrs = [vr for n, k in cosim.MEASUREMENT for vr in pf.vrs(n, k)]
    u_vrs = [vr for n, k in cosim.MEASUREMENT for vr in cf.vrs(n, k)]
    taus = [[], []]
    t = 0.0
    for _ in range(700):
        for k, (c, p) in enumerate(pairs):
            c.setReal(u_vrs, p.getReal(y_vrs))
            c.doStep(currentCommunicationPoint=t, communicationStepSize=1e-3)
            tau = c.getReal(cf.vrs("tau", 7))
            p.setReal(pf.vrs("tau", 7), tau)
            p.doStep(currentCommunicationPoint=t, communicationStepSize=1e-3)
            taus[k].append(tau)
        t += 1e-3
    for c, p in pairs:
        c.terminate()
        p.terminate()
        c.freeInstance()
        p.freeInstance()
    assert taus[0] == taus[1]
    assert np.array_equal(np.array(taus[0]), fmpy_run["tau"][:700])


def test_the_fmus_print_nothing_to_stdout_or_stderr(repo_root, fmus):
    """A co-simulation with logging on and a few errors, in a fresh interpreter whose logger only collects:
    the FMUs themselves write nothing to stdout or stderr (everything goes through the logger)."""
    code = f"""
import ctypes, sys
sys.path.insert(0, {str(repo_root / "examples")!r})
import cosim_fmpy as cs
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.logging import addLoggerProxy
got = []
fn = fmi2CallbackLoggerTYPE(lambda env, name, status, cat, msg: got.append((status, msg)))
cb = fmi2CallbackFunctions()
cb.logger = fn
addLoggerProxy(ctypes.byref(cb))
cs.cosimulate({str(fmus["tspvc_controller"])!r}, {str(fmus["panda_plant"])!r}, max_ticks=200)
for ident in ("tspvc_controller", "panda_plant"):
    f = cs.Fmu({str(fmus["tspvc_controller"])!r} if ident == "tspvc_controller" else {str(fmus["panda_plant"])!r})
    s = FMU2Slave(guid=f.md.guid, unzipDirectory=f.unzipdir, modelIdentifier=ident, instanceName="x")
    s.instantiate(callbacks=cb, loggingOn=True)
    try:
        s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    except FMICallException:
        pass
    s.reset()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    s.terminate()
    s.freeInstance()
assert any(st == 3 for st, _ in got) and any(st == 0 for st, _ in got), got
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout == "" and r.stderr == "", (r.stdout, r.stderr)

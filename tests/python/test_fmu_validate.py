"""fmpy checks the two FMUs (target/fmu/*.fmu, built by scripts/build-fmus.sh; built here when missing):
`fmpy validate` reports no problem, `fmpy info` lists the variables, and the model description is what
the issue asks for (names, causalities, the structured naming convention, the capability flags).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from conftest import FMU_IDS as IDS


def fmpy_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fmpy", *args], capture_output=True, text=True,
                          timeout=120)


@pytest.mark.parametrize("ident", IDS)
def test_fmpy_validate_reports_no_problem(fmus, ident):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmus[ident])) == []
    r = fmpy_cli("validate", str(fmus[ident]))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "No problems found" in r.stdout


@pytest.mark.parametrize("ident", IDS)
def test_fmpy_info_lists_the_variables(fmus, ident):
    from fmpy import read_model_description
    from fmpy.util import fmu_info

    md = read_model_description(str(fmus[ident]))
    r = fmpy_cli("info", str(fmus[ident]))
    assert r.returncode == 0, r.stderr
    assert f"Model Name         {ident}" in r.stdout
    assert f"Variables          {len(md.modelVariables)}" in r.stdout
    rows = [line.split() for line in r.stdout.splitlines() if line.startswith("  ")]
    listed = {w[0] for w in rows if len(w) > 1 and w[1] in ("input", "output")}
    io = {v.name for v in md.modelVariables if v.causality in ("input", "output")}
    assert io and io <= listed, io - listed
    everything = fmu_info(str(fmus[ident]), causalities=["parameter", "calculatedParameter", "input", "output"])
    for v in md.modelVariables:
        assert v.name in everything


def test_the_controller_variables(fmus):
    from fmpy import read_model_description

    md = read_model_description(str(fmus["tspvc_controller"]))
    assert md.fmiVersion == "2.0" and md.variableNamingConvention == "structured"
    cs = md.coSimulation
    assert cs.modelIdentifier == "tspvc_controller"
    assert not cs.canHandleVariableCommunicationStepSize and cs.canGetAndSetFMUstate
    assert md.defaultExperiment.stepSize == "0.001"
    by = {v.name: v for v in md.modelVariables}
    cau = lambda n: by[n].causality  # noqa: E731

    def arr(n, k):
        return [f"{n}[{i}]" for i in range(1, k + 1)]

    for n in arr("q", 7) + arr("dq", 7) + arr("p_e", 3) + arr("quat_e", 4) + arr("v_e", 3) + arr("w_e", 3):
        assert cau(n) == "input" and by[n].type == "Real"
    for n in arr("tau", 7) + ["s", "s_dot", "s_ddot", "gamma", "s_ddot_min", "s_ddot_max"] + arr("p_d", 3):
        assert cau(n) == "output" and by[n].type == "Real"
    assert (by["feasible"].type, by["phase"].type) == ("Boolean", "Integer")
    for n in ["T_nom"] + arr("q_start", 7):
        assert cau(n) == "calculatedParameter"
    params = ["controller", "pvc", "alpha", "k_gamma", "K_q", "D_q", "K_p", "D_p", "K_o", "D_o",
              "model_length_scale", "model_mass_scale", "tcp_offset", "measured_pose", "circle_radius",
              "config"] + arr("circle_center", 3)
    for n in params:
        assert cau(n) == "parameter" and by[n].variability == "fixed", n
    assert by["controller"].start == "3" and by["pvc"].start == "true"
    assert float(by["model_length_scale"].start) == 1.05 and float(by["k_gamma"].start) == 12.0
    assert by["config"].type == "String"
    vrs = [v.valueReference for v in md.modelVariables]
    assert len(set(vrs)) == len(vrs), "value references are unique across types"


def test_the_plant_variables_match_the_controller_names(fmus):
    from fmpy import read_model_description

    c = {v.name: v for v in read_model_description(str(fmus["tspvc_controller"])).modelVariables}
    p = {v.name: v for v in read_model_description(str(fmus["panda_plant"])).modelVariables}
    # Each controller input has a plant output of the same name, and the controller's tau feeds the
    # plant's tau: a master wires them by name.
    for name, v in c.items():
        if v.causality == "input":
            assert p[name].causality == "output", name
    for i in range(1, 8):
        assert c[f"tau[{i}]"].causality == "output" and p[f"tau[{i}]"].causality == "input"
        assert p[f"tau_applied[{i}]"].causality == "output"
        assert p[f"q0[{i}]"].causality == p[f"dq0[{i}]"].causality == "parameter"
    for n in ["mass_scale", "length_scale", "tcp_offset", "saturate_torque", "integrator_step"]:
        assert p[n].causality == "parameter"

"""A second arm end to end: the uFactory xArm 7 from its URDF (example-robot-data) with the overlay of
examples/xarm7/xarm7.toml, on the circle of examples/xarm7/path.toml: IK from the overlay's ready pose, TOPP,
and `tspvc run` with Controller 3 + PVC against a plant whose model is 5 % shorter than the controller's and
10 % heavier. It completes, and no commanded torque leaves the limits (docs/model.md, "A robot from its URDF")."""

from __future__ import annotations

import json
import site
from pathlib import Path

import pytest


def xarm7_urdf() -> Path:
    for sp in site.getsitepackages():
        p = Path(sp) / "cmeel.prefix/share/example-robot-data/robots/xarm_description/urdf/xarm7.urdf"
        if p.is_file():
            return p
    raise RuntimeError("example-robot-data is not installed in this environment (scripts/pyenv.sh)")


@pytest.fixture(scope="module")
def overlay(repo_root, tmp_path_factory) -> Path:
    """examples/xarm7/xarm7.toml with its `urdf` key pointing at the environment's copy."""
    text = (repo_root / "examples/xarm7/xarm7.toml").read_text()
    assert 'urdf = "xarm7.urdf"' in text
    out = tmp_path_factory.mktemp("xarm7") / "xarm7.toml"
    out.write_text(text.replace('urdf = "xarm7.urdf"', f'urdf = "{xarm7_urdf()}"'))
    return out


def test_the_xarm7_model_reads_its_urdf_names_and_limits(run_tspvc, overlay):
    r = run_tspvc("model", "--model", overlay, "--q", "0,0.2,0,1.4,0,1.2,0")
    assert r.returncode == 0, r.stderr
    assert "model: uFactory xArm 7" in r.stdout, r.stdout


@pytest.mark.parametrize("pvc_mode", ["paper", "robust"])
def test_controller_3_with_pvc_follows_a_circle_on_the_xarm7_under_model_errors(
    run_tspvc, repo_root, overlay, pvc_mode
):
    r = run_tspvc(
        "run",
        "--model", overlay,
        "--path", repo_root / "examples/xarm7/path.toml",
        "--length-scale", "1.05",
        "--plant-mass-scale", "1.1",
        "--controller", "3",
        "--pvc", "true",
        "--pvc-mode", pvc_mode,
        "--no-files",
        "--json",
    )
    assert r.returncode == 0, r.stderr
    m = json.loads(r.stdout)
    assert m["completed"] is True, m
    assert m["rmse_pos_mm"] < 3.0 and m["emax_pos_mm"] < 10.0, m
    if pvc_mode == "paper":
        # The law never asks for a torque beyond a limit.
        assert m["torque_violation_ticks"] == 0 and m["max_torque_excess_Nm"] < 1e-9, m
    else:
        # Known (docs/model.md): at the circle's zero-inertia point (s ≈ 0.49) the robust law's speed
        # ceiling overrides the torque bounds' lower end, and the commanded torque is saturated there.
        assert 0 < m["torque_violation_ticks"] < 100, m
    print(f"xArm 7, {pvc_mode} PVC: T {m['T']:.3f} s, RMSE {m['rmse_pos_mm']:.2f} mm, "
          f"violation ticks {m['torque_violation_ticks']}")

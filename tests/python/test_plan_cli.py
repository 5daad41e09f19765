"""`tspvc plan` on the paper's circle: the plan.json contract, the geometry of the planned TCP path, the joint
limits, the paper's T_nom, and the one-line usage errors (docs/planning.md, `tspvc plan`)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import tspvc_helpers as h
from conftest import SCHEMES

PLAN_KEYS = {"T_nom", "s", "q", "sdot", "sddot", "tcp_pose"}
N = 1000  # the default grid


@pytest.mark.parametrize("scheme", SCHEMES)
def test_plan_json_has_exactly_the_keys_and_lengths(circle_plans, scheme):
    plan = circle_plans[scheme]["plan"]
    assert set(plan) == PLAN_KEYS
    for k in ("s", "q", "sdot", "sddot", "tcp_pose"):
        assert len(plan[k]) == N + 1, f"{k}: {len(plan[k])} entries"
    assert all(len(q) == 7 for q in plan["q"])
    assert all(np.array(p).shape == (4, 4) for p in plan["tcp_pose"])
    s = np.array(plan["s"])
    np.testing.assert_allclose(s, np.linspace(0.0, 1.0, N + 1), rtol=0, atol=1e-15)
    assert isinstance(plan["T_nom"], float) and math.isfinite(plan["T_nom"])


@pytest.mark.parametrize("scheme", SCHEMES)
def test_plan_agrees_with_the_coefficient_file(circle_plans, scheme):
    plan = circle_plans[scheme]["plan"]
    coef = circle_plans[scheme]["coef"]
    assert plan["T_nom"] == pytest.approx(coef["T_nom"], rel=1e-15)
    np.testing.assert_array_equal(plan["s"], coef["s"])
    np.testing.assert_allclose(plan["sdot"], coef["sdot"], rtol=1e-15, atol=0)
    s = np.array(plan["s"])
    sdot = np.array(plan["sdot"])
    # T_nom is Σ 2Δ/(ṡ_i + ṡ_{i+1}); s̈ per interval is (x_{i+1} − x_i)/(2Δ), the last node repeating the last.
    assert plan["T_nom"] == pytest.approx(h.traversal_time(s, sdot), rel=1e-12)
    x = sdot**2
    u = np.diff(x) / (2 * np.diff(s))
    sddot = np.array(plan["sddot"])
    np.testing.assert_allclose(sddot[:-1], u, rtol=1e-9, atol=1e-9 * np.max(np.abs(u)))
    assert sddot[-1] == sddot[-2]
    # The stdout line echoes T_nom.
    assert f"T_nom = {plan['T_nom']:.4f} s" in circle_plans[scheme]["stdout"]


@pytest.mark.parametrize("scheme", SCHEMES)
def test_tcp_poses_lie_on_the_circle_with_the_fixed_orientation(circle_plans, scheme):
    plan = circle_plans[scheme]["plan"]
    s = np.array(plan["s"])
    poses = np.array(plan["tcp_pose"])
    np.testing.assert_array_equal(poses[:, 3, :], np.tile([0.0, 0.0, 0.0, 1.0], (N + 1, 1)))
    perr = np.linalg.norm(poses[:, :3, 3] - h.circle_position(s), axis=1)
    assert perr.max() <= 1e-6, f"TCP {perr.max():.2e} m off the circle at s = {s[np.argmax(perr)]}"
    r_d = h.rot_x(math.pi) @ h.rot_x(math.pi / 4)
    np.testing.assert_allclose(r_d, h.rot_x(5 * math.pi / 4), atol=1e-15)
    rerr = np.max(np.abs(poses[:, :3, :3] - r_d), axis=(1, 2))
    assert rerr.max() <= 1e-6, f"TCP rotation {rerr.max():.2e} off rot(x, 5π/4) at s = {s[np.argmax(rerr)]}"
    print(f"\n{scheme}: max position error {perr.max():.2e} m, max rotation entry error {rerr.max():.2e}")


@pytest.mark.parametrize("scheme", SCHEMES)
def test_tcp_poses_are_the_forward_kinematics_of_q_on_the_scaled_model(circle_plans, scheme):
    """Independent FK (NumPy, lengths × 1.05) of the written q reproduces the written poses."""
    plan = circle_plans[scheme]["plan"]
    m = h.PandaModel(length_scale=1.05)
    for i in range(0, N + 1, 50):
        tcp = m.forward_kinematics(plan["q"][i])["tcp"]
        np.testing.assert_allclose(tcp, plan["tcp_pose"][i], rtol=0, atol=1e-12, err_msg=f"node {i}")
    # On the unscaled model the same q misses the circle by centimetres: the plan is on the 1.05 model.
    tcp1 = h.PandaModel().forward_kinematics(plan["q"][0])["tcp"]
    assert np.linalg.norm(tcp1[:3, 3] - h.circle_position(0.0)) > 0.01


@pytest.mark.parametrize("scheme", SCHEMES)
def test_q_within_the_panda_joint_limits(circle_plans, scheme):
    m = h.PandaModel()
    q = np.array(circle_plans[scheme]["plan"]["q"])
    assert q.shape == (N + 1, 7)
    below = q - m.q_min
    above = m.q_max - q
    assert below.min() >= 0.0, f"joint {np.unravel_index(below.argmin(), q.shape)[1] + 1} below q_min"
    assert above.min() >= 0.0, f"joint {np.unravel_index(above.argmin(), q.shape)[1] + 1} above q_max"
    # The joints really move along the circle.
    assert np.max(q.max(axis=0) - q.min(axis=0)) > 0.1


def test_T_nom_is_within_2_percent_of_the_paper(circle_plans):
    t = circle_plans["collocation"]["plan"]["T_nom"]
    rel = abs(t - h.PAPER_T_NOM) / h.PAPER_T_NOM
    print(f"\nT_nom = {t:.6f} s vs the paper's {h.PAPER_T_NOM} s: {100 * rel:.2f} %")
    assert rel <= 0.02, f"T_nom = {t} s is {100 * rel:.2f} % from the paper's 0.586 s"


BAD = [
    (["--grid", "1"], "--grid"),
    (["--scheme", "foo"], "--scheme"),
    (["--length-scale", "-1"], "--length-scale"),
    (["--seed", "1,2,3"], "--seed"),
    (["--acceleration-limits", "1,1,1,1,1,1,-1"], "--acceleration-limits"),
    (["--sdot-end", "nan"], "--sdot-end"),
]


def test_acceleration_limits_and_end_speed_change_the_plan(run_tspvc, tmp_path):
    """Joint acceleration limits slow the circle down; a given end speed shortens it; an end speed the path
    cannot reach from rest is an infeasible-TOPP error, exit code 1, naming the speeds."""
    def t_nom(*args):
        out = tmp_path / "p.json"
        r = run_tspvc("plan", *args, "--out", out)
        assert r.returncode == 0, r.stderr
        return json.loads(out.read_text())["T_nom"]

    base = t_nom()
    assert t_nom("--acceleration-limits", "15,7.5,10,12.5,15,20,20") > 2 * base
    assert t_nom("--sdot-end", "0.5") < base
    r = run_tspvc("plan", "--sdot-start", "5")
    assert r.returncode == 1 and "start speed" in r.stderr and r.stderr.count("\n") == 1, r.stderr


@pytest.mark.parametrize("args,names", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_is_a_one_line_usage_error(run_tspvc, tmp_path, args, names):
    out = tmp_path / "plan.json"
    r = run_tspvc("plan", *args, "--out", out)
    _check_usage_error(r, args, names)
    assert not out.exists(), "a failed plan must not write its output"


def test_missing_path_file_is_a_one_line_usage_error(run_tspvc, tmp_path):
    missing = tmp_path / "no_such_path.toml"
    r = run_tspvc("plan", "--path", missing, "--out", tmp_path / "plan.json")
    # The message names the file that was given to --path.
    _check_usage_error(r, ["--path", str(missing)], str(missing))
    assert "path" in r.stderr


def _check_usage_error(r, args, names):
    assert r.returncode == 2, f"{args}: exit code {r.returncode}, stderr: {r.stderr!r}"
    err = r.stderr.rstrip("\n")
    assert err.startswith("error: "), f"{args}: stderr does not start with 'error: ': {r.stderr!r}"
    assert "\n" not in err, f"{args}: the error is not one line: {r.stderr!r}"
    assert names in err, f"{args}: the error does not name {names}: {r.stderr!r}"
    assert r.stdout == "", f"{args}: printed on stdout: {r.stdout!r}"

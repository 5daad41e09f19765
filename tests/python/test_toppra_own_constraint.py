"""toppra 0.6.10 end to end with its own `JointTorqueConstraint` against our plan (docs/equations.md §6.11).

The inverse dynamics is an independent NumPy RNEA of the modified-DH Panda read from
controller/models/panda.toml (tspvc_helpers.PandaModel), with the controller model's length scale 1.05 applied
as docs/model.md defines it. It is first validated against the Pinocchio values of tests/data/panda_golden.json
(unscaled model) and against `tspvc model --length-scale 1.05` (scaled model). The joint path is toppra's
`SplineInterpolator(ik_s, ik_q, bc_type="not-a-knot")` through our IK samples; the grid is ours.

Measured (toppra 0.6.10, N = 1000, both schemes): max|Δṡ| ≈ 8.7e-8·max ṡ and |ΔT|/T ≈ 3.6e-8, the same as
with the tabulated coefficients: what is left is toppra's TINY shrink of its forward pass. The tolerances
below are ~10× that (the brief's starting point was 1e-4 for both).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import tspvc_helpers as h
from conftest import SCHEMES

SDOT_TOL = 1e-6  # × max ṡ   (seen: 8.7e-8)
T_TOL = 4e-7  # relative      (seen: 3.6e-8)
GOLDEN_TOL = 1e-9  # absolute, N·m (and m for the poses)


@pytest.fixture(scope="module")
def golden():
    return h.load_golden()


def test_numpy_rnea_matches_pinocchio_golden_values(golden):
    """tau_rnea, g, n (and B, the flange and TCP poses) of every golden case, unscaled model, to 1e-9."""
    m = h.PandaModel(length_scale=1.0)
    assert m.dof == 7
    assert len(golden["cases"]) >= 5
    for case in golden["cases"]:
        q, qd, qdd = (np.array(case[k], dtype=float) for k in ("q", "qd", "qdd"))
        name = case["name"]
        for fn in (m.rnea, m.rnea_scalar):
            tau = fn(q, qd, qdd)
            np.testing.assert_allclose(tau, case["tau_rnea"], rtol=0, atol=GOLDEN_TOL, err_msg=f"{name} tau_rnea ({fn.__name__})")
            np.testing.assert_allclose(fn(q, np.zeros(7), np.zeros(7)), case["g"], rtol=0, atol=GOLDEN_TOL, err_msg=f"{name} g")
            np.testing.assert_allclose(fn(q, qd, np.zeros(7)), case["n"], rtol=0, atol=GOLDEN_TOL, err_msg=f"{name} n")
        np.testing.assert_allclose(m.mass_matrix(q), case["M"], rtol=0, atol=GOLDEN_TOL, err_msg=f"{name} M")
        fk = m.forward_kinematics(q)
        np.testing.assert_allclose(fk["flange"], case["T_flange"], rtol=0, atol=GOLDEN_TOL, err_msg=f"{name} T_flange")
        np.testing.assert_allclose(fk["tcp"], case["T_tcp"], rtol=0, atol=GOLDEN_TOL, err_msg=f"{name} T_tcp")
        # Non-trivial values: a broken recursion that returned zeros could not pass.
        assert np.max(np.abs(case["tau_rnea"])) > 1.0


def test_length_scale_scales_lengths_only():
    m1 = h.PandaModel(length_scale=1.0)
    m2 = h.PandaModel(length_scale=1.05)
    for l1, l2 in zip(m1.links + [m1.flange], m2.links + [m2.flange]):
        assert l2.a == pytest.approx(1.05 * l1.a, abs=1e-15)
        assert l2.d == pytest.approx(1.05 * l1.d, abs=1e-15)
        assert l2.alpha == l1.alpha and l2.mass == l1.mass
        np.testing.assert_allclose(l2.com, 1.05 * l1.com, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(l2.inertia, l1.inertia)
    assert m2.tcp_offset == pytest.approx(1.05 * 0.1034, abs=1e-15)
    assert m2.flange.d == pytest.approx(1.05 * 0.107, abs=1e-15)
    np.testing.assert_array_equal(m2.tau_max, m1.tau_max)


@pytest.mark.parametrize("case_index", [0, 2, 3])
def test_scaled_numpy_model_matches_tspvc_model(run_tspvc, golden, case_index):
    """The 1.05-scaled NumPy model against the Rust one (`tspvc model --length-scale 1.05 --json`)."""
    case = golden["cases"][case_index]
    fmt = lambda v: ",".join(repr(float(x)) for x in v)  # noqa: E731
    r = run_tspvc(
        "model", "--q", fmt(case["q"]), "--dq", fmt(case["qd"]), "--ddq", fmt(case["qdd"]),
        "--length-scale", "1.05", "--json",
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    m = h.PandaModel(length_scale=1.05)
    q, qd, qdd = (np.array(case[k], dtype=float) for k in ("q", "qd", "qdd"))
    np.testing.assert_allclose(m.rnea(q, qd, qdd), out["tau"], rtol=0, atol=GOLDEN_TOL)
    np.testing.assert_allclose(m.gravity_torque(q), out["gravity"], rtol=0, atol=GOLDEN_TOL)
    np.testing.assert_allclose(m.nonlinear_effects(q, qd), out["nonlinear"], rtol=0, atol=GOLDEN_TOL)
    np.testing.assert_allclose(m.mass_matrix(q), out["mass_matrix"], rtol=0, atol=GOLDEN_TOL)
    np.testing.assert_allclose(m.forward_kinematics(q)["tcp"], out["tcp_pose"], rtol=0, atol=GOLDEN_TOL)
    # ... and the scale matters: the unscaled model is far from it.
    assert np.max(np.abs(h.PandaModel().rnea(q, qd, qdd) - np.array(out["tau"]))) > 1e-2


@pytest.mark.parametrize("scheme", SCHEMES)
def test_toppra_joint_torque_constraint_matches_our_plan(circle_plans, toppra_module, scheme):
    import toppra.constraint as tc

    coef = circle_plans[scheme]["coef"]
    assert coef["scheme"] == scheme
    model = h.PandaModel(length_scale=coef["model_length_scale"])
    assert coef["model_length_scale"] == 1.05 and coef["model_mass_scale"] == 1.0
    np.testing.assert_array_equal(model.tau_max, coef["tau_max"])
    np.testing.assert_array_equal(model.tau_min, coef["tau_min"])
    s = np.array(coef["s"])
    ik_s = np.array(coef["ik_s"])
    ik_q = np.array(coef["ik_q"])
    assert ik_q.shape == (201, 7) and ik_s[0] == 0.0 and ik_s[-1] == 1.0
    path = toppra_module.SplineInterpolator(ik_s, ik_q, bc_type="not-a-knot")
    cons = tc.JointTorqueConstraint(
        model.inv_dyn,
        np.stack([model.tau_min, model.tau_max], axis=1),
        np.zeros(7),
        discretization_scheme=h.scheme_type(scheme),
    )

    # toppra's own coefficients (three inv_dyn calls per point) against our tables: same spline, same model.
    a, b, c, _F, _g, _, _ = cons.compute_constraint_params(path, s)
    for name, theirs in (("a", a), ("b", b), ("c", c)):
        ours = np.array(coef[name])
        err = np.max(np.abs(theirs[:, :7] - ours)) / np.max(np.abs(ours))
        assert err <= 1e-10, f"{scheme}: toppra's {name} differs from ours by {err:.2e} of max |{name}|"

    _sdd, sd, _K = h.solve_toppra([cons], path, s)
    ours = np.array(coef["sdot"])
    label = f"Panda circle, JointTorqueConstraint + numpy RNEA, {scheme}"
    h.assert_profiles_agree(s, ours, sd, coef["T_nom"], label, SDOT_TOL, T_TOL)

    # The same solve on our tabulated coefficients: the two toppra runs differ only by the coefficient
    # round-off, so they agree far more tightly than either agrees with us.
    Tab = h.make_tabulated_constraint_class()
    tab = Tab(s, coef["a"], coef["b"], coef["c"], coef["tau_min"], coef["tau_max"], h.scheme_type(scheme))
    _sdd2, sd_tab, _K2 = h.solve_toppra([tab], path, s)
    d_own_tab = float(np.max(np.abs(sd - sd_tab)) / ours.max())
    print(f"  toppra own constraint vs tabulated: max|Δṡ|/max ṡ = {d_own_tab:.2e}")
    assert d_own_tab <= 1e-9

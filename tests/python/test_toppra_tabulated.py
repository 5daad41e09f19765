"""Our TOPP-RA against toppra 0.6.10 on the same tabulated problems (docs/equations.md §6.10, the closed-form problems).

The grid and the coefficient tables a, b, c (τ = a s̈ + b ṡ² + c) that our planner used are fed to toppra
through `TabulatedLinearConstraint` (tspvc_helpers): F = [I; −I], g = [τ_max; −τ_min], `identical = True`,
and for `Interpolation` the tables go through `canlinear_colloc_to_interpolate(..., identical=True)` exactly
as toppra's own JointTorqueConstraint does. toppra is solved with the Seidel wrapper; T is computed with our
formula Σ 2Δ/(√x_i + √x_{i+1}) for both ṡ.

Required: max |ṡ_ours − ṡ_toppra| ≤ 1e-5·max ṡ and |T_ours − T_toppra| ≤ 1e-5·T.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import tspvc_helpers as h
from conftest import SCHEMES

SDOT_TOL = 1e-5  # × max ṡ
T_TOL = 1e-5  # relative


def _compare(s, sdot_ours, sdot_toppra, t_reported, label):
    """Asserts the two profiles agree; returns (max |Δṡ|/max ṡ, |ΔT|/T)."""
    s = np.asarray(s)
    ours = np.asarray(sdot_ours)
    theirs = np.asarray(sdot_toppra)
    assert ours.shape == theirs.shape == s.shape, label
    assert np.all(np.isfinite(theirs)), f"{label}: toppra's ṡ has NaN"
    # Rest to rest, and a profile that actually moves.
    assert ours[0] == 0.0 and ours[-1] == 0.0, label
    assert abs(theirs[0]) < 1e-12 and abs(theirs[-1]) < 1e-6, label
    assert np.all(ours[1:-1] > 0.0), f"{label}: our profile stops inside the path"
    # Our own T (as written by the Rust code) is the formula applied to our ṡ.
    d_sdot, d_t = h.assert_profiles_agree(s, ours, theirs, t_reported, label, SDOT_TOL, T_TOL)
    # toppra's forward pass shrinks each x_{i+1} by TINY = 1e-8 (reachability_algorithm.py), so its profile
    # lies below ours (by up to ~1e-7·max ṡ here); near a switch point the lower start can end up a few 1e-9
    # above. A systematic error of ours in either direction would break this one-sided check.
    excess = float(np.max(theirs - ours) / ours.max())
    assert excess <= 1e-8, f"{label}: toppra's ṡ exceeds ours by {excess:.2e}·max ṡ"
    return d_sdot, d_t


@pytest.mark.parametrize("scheme", SCHEMES)
def test_panda_circle_tabulated_coefficients_match_toppra(circle_plans, toppra_module, scheme):
    coef = circle_plans[scheme]["coef"]
    assert coef["scheme"] == scheme
    assert coef["model_length_scale"] == 1.05 and coef["model_mass_scale"] == 1.0
    s = np.array(coef["s"])
    assert len(s) == 1001 and s[0] == 0.0 and s[-1] == 1.0
    a, b, c = (np.array(coef[k]) for k in "abc")
    assert a.shape == b.shape == c.shape == (1001, 7)
    Tab = h.make_tabulated_constraint_class()
    cons = Tab(s, a, b, c, coef["tau_min"], coef["tau_max"], h.scheme_type(scheme))
    assert cons.identical and cons.get_discretization_type() == h.scheme_type(scheme)
    # Any path over [0, 1] with 7 dof will do for a tabulated constraint; use the real one.
    path = toppra_module.SplineInterpolator(coef["ik_s"], np.array(coef["ik_q"]), bc_type="not-a-knot")
    _sdd, sd, K = h.solve_toppra([cons], path, s)
    assert K.shape == (1001, 2)
    _compare(s, coef["sdot"], sd, coef["T_nom"], f"Panda circle, tabulated, {scheme}")


def test_interpolation_is_not_collocation(circle_plans):
    """The two schemes really are different problems here (interpolation also constrains the end of each
    interval, so it is slower), so the two parametrized cases above are not one check run twice."""
    tc = circle_plans["collocation"]["coef"]["T_nom"]
    ti = circle_plans["interpolation"]["coef"]["T_nom"]
    assert ti > tc * (1 + 1e-4), (tc, ti)


TOY = [f"two_link_{s}_{n}" for s in SCHEMES for n in (100, 500, 1000)] + [
    f"double_integrator_{s}_100" for s in SCHEMES
]


@pytest.mark.parametrize("name", TOY)
def test_dumped_toy_problem_matches_toppra(toppra_dump_dir, toppra_module, name):
    with open(toppra_dump_dir / f"{name}.json") as f:
        d = json.load(f)
    pb = d["problem"]
    scheme = pb["scheme"].lower()
    assert scheme in name
    assert pb["sdot_start"] == 0.0 and pb["sdot_end"] == 0.0
    grid, a, b, c, lo, hi = h.stage_tables(pb)
    n = int(name.rsplit("_", 1)[1])
    assert len(grid) == n + 1
    Tab = h.make_tabulated_constraint_class()
    cons = Tab(grid, a, b, c, lo, hi, h.scheme_type(scheme))
    if "waypoints" in d:
        ss = [w[0] for w in d["waypoints"]]
        qs = np.array([w[1] for w in d["waypoints"]])
        path = toppra_module.SplineInterpolator(ss, qs, bc_type="not-a-knot")
    else:
        path = h.dummy_path(a.shape[1])
    _sdd, sd, K = h.solve_toppra([cons], path, grid)
    _compare(grid, d["sdot"], sd, d["t_nom"], f"{name}, tabulated")
    # The controllable sets of the backward pass (in x = ṡ²) agree too.
    ko = np.array(d["profile"]["controllable"])
    dk = np.max(np.abs(K - ko)) / ko[:, 1].max()
    assert dk <= 1e-9, f"{name}: controllable sets differ by {dk:.2e}·max x"
    if name.startswith("double_integrator"):
        # |s̈| ≤ A = 2 rest to rest over [0, 1]: T = 2/√A, reached to O(Δs) (docs/equations.md §6.10, the double integrator).
        assert hi[0] == 2.0
        t_exact = 2.0 / np.sqrt(2.0)
        assert abs(d["t_nom"] - t_exact) <= 2.0 / n * t_exact

"""Helpers of the Python cross-checks (and of bench/toppra_bench.py): an independent NumPy rigid-body model of
the Panda read from controller/models/panda.toml, toppra problem builders, and the traversal time formula.

Nothing here imports or calls the Rust code; the tests compare what this module computes with what the
`tspvc` binary writes.

Model conventions (docs/model.md, controller/models/panda.toml): Craig modified DH, the transform from
frame i-1 to frame i is RotX(alpha) TransX(a) RotZ(q_i + theta_offset) TransZ(d); each link carries its mass,
its centre of mass `com` in the link frame and its inertia tensor about the CoM with axes parallel to the link
frame; the fixed `[flange]` row follows joint 7 and the TCP is TransZ(tcp_offset) after the flange;
`gravity` is in the base frame. `length_scale` multiplies every DH a and d (flange included), the TCP offset
and every com; masses and inertias are unchanged (mass_scale is not needed here).
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[2]
PANDA_TOML = REPO_ROOT / "controller" / "models" / "panda.toml"
PANDA_GOLDEN = REPO_ROOT / "tests" / "data" / "panda_golden.json"

# The paper's circle (docs/planning.md, `tspvc plan`): p_d(s) = [0.384 + 0.2 cos 2πs, 0.2 sin 2πs, 0.413] and
# R_d = rot(x, π)·rot(x, π/4) = rot(x, 5π/4).
CIRCLE_CENTRE = np.array([0.384, 0.0, 0.413])
CIRCLE_RADIUS = 0.2
PAPER_T_NOM = 0.586  # s, the paper's nominal traversal time of the circle (docs/equations.md §6.10, the anchor)


def rot_x(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_z(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def circle_position(s) -> np.ndarray:
    s = np.asarray(s, dtype=float)
    w = 2.0 * math.pi * s
    return np.stack(
        [0.384 + 0.2 * np.cos(w), 0.2 * np.sin(w), np.full_like(w, 0.413)], axis=-1
    )


# ---------------------------------------------------------------------------------------------------------
# The rigid-body model
# ---------------------------------------------------------------------------------------------------------


@dataclass
class Link:
    a: float
    d: float
    alpha: float
    theta_offset: float
    mass: float
    com: np.ndarray  # (3,), link frame
    inertia: np.ndarray  # (3, 3), about the CoM, link axes
    # Derived: RotX(alpha), and p, the origin of frame i in frame i-1: RotX(alpha)·([a, 0, 0] + RotZ(θ)·[0, 0, d])
    # = [a, -sin(alpha) d, cos(alpha) d] (RotZ leaves the z-axis unchanged).
    rx: np.ndarray = None  # type: ignore[assignment]
    p: np.ndarray = None  # type: ignore[assignment]

    def __post_init__(self):
        self.rx = rot_x(self.alpha)
        self.p = np.array(
            [self.a, -math.sin(self.alpha) * self.d, math.cos(self.alpha) * self.d]
        )


class PandaModel:
    """The Panda of controller/models/panda.toml, read with tomllib, with the length scale applied."""

    def __init__(self, toml_path: Path = PANDA_TOML, length_scale: float = 1.0):
        if not (length_scale > 0 and math.isfinite(length_scale)):
            raise ValueError(f"length_scale must be positive, got {length_scale}")
        with open(toml_path, "rb") as f:
            doc = tomllib.load(f)
        k = length_scale
        self.name = doc["name"]
        self.length_scale = k
        self.gravity = np.array(doc["gravity"], dtype=float)
        self.tcp_offset = k * float(doc["tcp_offset"])
        fl = doc["flange"]
        self.flange = Link(
            a=k * fl["a"],
            d=k * fl["d"],
            alpha=fl["alpha"],
            theta_offset=fl["theta_offset"],
            mass=0.0,
            com=np.zeros(3),
            inertia=np.zeros((3, 3)),
        )
        self.links: list[Link] = []
        q_min, q_max, tau_max, tau_min = [], [], [], []
        for j in doc["joint"]:
            it = j["inertia"]
            inertia = np.array(
                [
                    [it["xx"], it["xy"], it["xz"]],
                    [it["xy"], it["yy"], it["yz"]],
                    [it["xz"], it["yz"], it["zz"]],
                ],
                dtype=float,
            )
            self.links.append(
                Link(
                    a=k * j["a"],
                    d=k * j["d"],
                    alpha=j["alpha"],
                    theta_offset=j["theta_offset"],
                    mass=float(j["mass"]),
                    com=k * np.array(j["com"], dtype=float),
                    inertia=inertia,
                )
            )
            q_min.append(j["q_min"])
            q_max.append(j["q_max"])
            tau_max.append(j["tau_max"])
            tau_min.append(j.get("tau_min", -j["tau_max"]))
        self.dof = len(self.links)
        self.q_min = np.array(q_min, dtype=float)
        self.q_max = np.array(q_max, dtype=float)
        self.tau_max = np.array(tau_max, dtype=float)
        self.tau_min = np.array(tau_min, dtype=float)
        # Flattened per-link constants for the hot loop of rnea().
        self._rx = [l.rx for l in self.links]
        self._rxT = [l.rx.T.copy() for l in self.links]
        self._p = [l.p for l in self.links]
        self._m = [l.mass for l in self.links]
        self._c = [l.com for l in self.links]
        self._I = [l.inertia for l in self.links]
        self._off = [l.theta_offset for l in self.links]
        self._scalar = [
            (
                math.cos(l.alpha),
                math.sin(l.alpha),
                float(l.p[0]),
                float(l.p[1]),
                float(l.p[2]),
                l.theta_offset,
                l.mass,
                float(l.com[0]),
                float(l.com[1]),
                float(l.com[2]),
                tuple(float(l.inertia[r, c]) for r, c in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))),
            )
            for l in self.links
        ]

    # --- kinematics -------------------------------------------------------------------------------------

    def joint_rotation(self, i: int, qi: float) -> np.ndarray:
        """R_{i-1,i} = RotX(alpha_i) RotZ(q_i + theta_offset_i)."""
        return self._rx[i] @ rot_z(qi + self._off[i])

    def forward_kinematics(self, q) -> dict:
        """Base-frame poses (4×4) of every link frame, the flange and the TCP."""
        q = np.asarray(q, dtype=float)
        t = np.eye(4)
        frames = []
        for i in range(self.dof):
            ti = np.eye(4)
            ti[:3, :3] = self.joint_rotation(i, q[i])
            ti[:3, 3] = self._p[i]
            t = t @ ti
            frames.append(t.copy())
        fl = np.eye(4)
        fl[:3, :3] = self.flange.rx @ rot_z(self.flange.theta_offset)
        fl[:3, 3] = self.flange.p
        flange = t @ fl
        tcp = flange.copy()
        tcp[:3, 3] = flange[:3, 3] + flange[:3, 2] * self.tcp_offset
        return {"links": frames, "flange": flange, "tcp": tcp}

    # --- dynamics ---------------------------------------------------------------------------------------

    def rnea(self, q, qd, qdd) -> np.ndarray:
        """τ = B(q) q̈ + C(q, q̇) q̇ + g(q): Craig's outward/inward Newton–Euler recursion in link frames.

        Gravity enters as a base acceleration v̇_0 = −gravity. No friction.
        """
        n = self.dof
        rot = [None] * n
        w = np.zeros(3)
        wd = np.zeros(3)
        vd = -self.gravity
        forces = [None] * n
        torques = [None] * n
        z = np.array([0.0, 0.0, 1.0])
        for i in range(n):
            r = self._rx[i] @ rot_z(q[i] + self._off[i])  # R_{i-1,i}
            rot[i] = r
            rt = r.T
            p = self._p[i]  # origin of frame i in frame i-1
            # Acceleration of origin i (in frame i-1 first): v̇_{i-1} + ω̇ × p + ω × (ω × p).
            vd = rt @ (vd + _cross(wd, p) + _cross(w, _cross(w, p)))
            w_prev = rt @ w
            w = w_prev + qd[i] * z
            wd = rt @ wd + _cross(w_prev, qd[i] * z) + qdd[i] * z
            c = self._c[i]
            vdc = vd + _cross(wd, c) + _cross(w, _cross(w, c))
            inertia = self._I[i]
            forces[i] = self._m[i] * vdc
            torques[i] = inertia @ wd + _cross(w, inertia @ w)
        tau = np.empty(n)
        f = np.zeros(3)
        nn = np.zeros(3)
        for i in range(n - 1, -1, -1):
            if i + 1 < n:
                r_next = rot[i + 1]
                f_next = r_next @ f
                nn = torques[i] + r_next @ nn + _cross(self._p[i + 1], f_next)
                f = forces[i] + f_next
            else:
                f = forces[i].copy()
                nn = torques[i].copy()
            nn = nn + _cross(self._c[i], forces[i])
            tau[i] = nn[2]
        return tau

    def rnea_scalar(self, q, qd, qdd) -> np.ndarray:
        """The same recursion as `rnea`, written on Python floats (no small-array NumPy overhead): about 4×
        faster, used as toppra's inv_dyn callback. Validated against the golden values like `rnea`."""
        n = self.dof
        consts = self._scalar
        # Python floats: indexing a NumPy array gives NumPy scalars, whose arithmetic is several times slower.
        q = q.tolist() if isinstance(q, np.ndarray) else q
        qd = qd.tolist() if isinstance(qd, np.ndarray) else qd
        qdd = qdd.tolist() if isinstance(qdd, np.ndarray) else qdd
        gx, gy, gz = self.gravity
        wx = wy = wz = 0.0
        ax = ay = az = 0.0  # ω̇
        vx, vy, vz = -gx, -gy, -gz  # v̇ (gravity as a base acceleration)
        rots = []
        fs = []
        ns = []
        for i in range(n):
            ca, sa, px, py, pz, off, m, cx, cy, cz, I = consts[i]
            th = q[i] + off
            ct, st = math.cos(th), math.sin(th)
            # R = RotX(alpha) RotZ(theta), rows.
            r00, r01, r02 = ct, -st, 0.0
            r10, r11, r12 = ca * st, ca * ct, -sa
            r20, r21, r22 = sa * st, sa * ct, ca
            rots.append((r00, r01, r02, r10, r11, r12, r20, r21, r22))
            # v̇_{i-1} + ω̇ × p + ω × (ω × p), in frame i-1.
            tx = wy * pz - wz * py
            ty = wz * px - wx * pz
            tz = wx * py - wy * px
            ux = vx + (ay * pz - az * py) + (wy * tz - wz * ty)
            uy = vy + (az * px - ax * pz) + (wz * tx - wx * tz)
            uz = vz + (ax * py - ay * px) + (wx * ty - wy * tx)
            # Into frame i: Rᵀ.
            vx = r00 * ux + r10 * uy + r20 * uz
            vy = r01 * ux + r11 * uy + r21 * uz
            vz = r02 * ux + r12 * uy + r22 * uz
            wpx = r00 * wx + r10 * wy + r20 * wz
            wpy = r01 * wx + r11 * wy + r21 * wz
            wpz = r02 * wx + r12 * wy + r22 * wz
            apx = r00 * ax + r10 * ay + r20 * az
            apy = r01 * ax + r11 * ay + r21 * az
            apz = r02 * ax + r12 * ay + r22 * az
            qdi = qd[i]
            # ω̇ = Rᵀω̇ + (Rᵀω) × q̇ z + q̈ z;  ω = Rᵀω + q̇ z.
            ax = apx + wpy * qdi
            ay = apy - wpx * qdi
            az = apz + qdd[i]
            wx, wy, wz = wpx, wpy, wpz + qdi
            # CoM acceleration and the link's force and moment.
            tx = wy * cz - wz * cy
            ty = wz * cx - wx * cz
            tz = wx * cy - wy * cx
            fx = m * (vx + (ay * cz - az * cy) + (wy * tz - wz * ty))
            fy = m * (vy + (az * cx - ax * cz) + (wz * tx - wx * tz))
            fz = m * (vz + (ax * cy - ay * cx) + (wx * ty - wy * tx))
            i00, i01, i02, i11, i12, i22 = I
            lx = i00 * wx + i01 * wy + i02 * wz
            ly = i01 * wx + i11 * wy + i12 * wz
            lz = i02 * wx + i12 * wy + i22 * wz
            nx = i00 * ax + i01 * ay + i02 * az + (wy * lz - wz * ly)
            ny = i01 * ax + i11 * ay + i12 * az + (wz * lx - wx * lz)
            nz = i02 * ax + i12 * ay + i22 * az + (wx * ly - wy * lx)
            fs.append((fx, fy, fz))
            ns.append((nx, ny, nz))
        tau = np.empty(n)
        fx = fy = fz = 0.0
        mx = my = mz = 0.0
        for i in range(n - 1, -1, -1):
            Fx, Fy, Fz = fs[i]
            Nx, Ny, Nz = ns[i]
            cx, cy, cz = consts[i][7:10]
            if i + 1 < n:
                r00, r01, r02, r10, r11, r12, r20, r21, r22 = rots[i + 1]
                px, py, pz = consts[i + 1][2:5]
                gx_ = r00 * fx + r01 * fy + r02 * fz
                gy_ = r10 * fx + r11 * fy + r12 * fz
                gz_ = r20 * fx + r21 * fy + r22 * fz
                hx = r00 * mx + r01 * my + r02 * mz
                hy = r10 * mx + r11 * my + r12 * mz
                hz = r20 * mx + r21 * my + r22 * mz
                mx = Nx + hx + (py * gz_ - pz * gy_)
                my = Ny + hy + (pz * gx_ - px * gz_)
                mz = Nz + hz + (px * gy_ - py * gx_)
                fx, fy, fz = Fx + gx_, Fy + gy_, Fz + gz_
            else:
                fx, fy, fz = Fx, Fy, Fz
                mx, my, mz = Nx, Ny, Nz
            mx += cy * Fz - cz * Fy
            my += cz * Fx - cx * Fz
            mz += cx * Fy - cy * Fx
            tau[i] = mz
        return tau

    def gravity_torque(self, q) -> np.ndarray:
        z = np.zeros(self.dof)
        return self.rnea(q, z, z)

    def nonlinear_effects(self, q, qd) -> np.ndarray:
        return self.rnea(q, qd, np.zeros(self.dof))

    def mass_matrix(self, q) -> np.ndarray:
        """B(q) column by column: B e_k = RNEA(q, 0, e_k) − g(q)."""
        g = self.gravity_torque(q)
        z = np.zeros(self.dof)
        cols = [self.rnea(q, z, e) - g for e in np.eye(self.dof)]
        return np.array(cols).T

    def inv_dyn(self, q, qd, qdd) -> np.ndarray:
        """toppra's callback signature: `rnea_scalar`."""
        return self.rnea_scalar(q, qd, qdd)


def _cross(a, b):
    """3-vector cross product (np.cross is slow on tiny arrays)."""
    return np.array(
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    )


def load_golden(path: Path = PANDA_GOLDEN) -> dict:
    with open(path) as f:
        return json.load(f)


# ---------------------------------------------------------------------------------------------------------
# TOPP helpers
# ---------------------------------------------------------------------------------------------------------


def traversal_time(s, sdot) -> float:
    """T = Σ 2Δ_i/(√x_i + √x_{i+1}) with √x = ṡ (docs/equations.md §6.1–6.4): the same formula for ours and toppra's ṡ."""
    s = np.asarray(s, dtype=float)
    sdot = np.asarray(sdot, dtype=float)
    return float(np.sum(2.0 * np.diff(s) / (sdot[:-1] + sdot[1:])))


def assert_profiles_agree(s, ours, theirs, t_reported, label, sdot_tol, t_tol):
    """toppra's ṡ (`theirs`) against ours on the grid s, T by `traversal_time` for both: our reported T must be
    that formula applied to our ṡ (to 1e-12), max |Δṡ|/max ṡ ≤ sdot_tol and |ΔT|/T ≤ t_tol. Prints both
    measures and returns them: (max |Δṡ|/max ṡ, |ΔT|/T)."""
    d_sdot = float(np.max(np.abs(ours - theirs)) / ours.max())
    t_ours = traversal_time(s, ours)
    t_toppra = traversal_time(s, theirs)
    assert abs(t_ours - t_reported) <= 1e-12 * t_ours, f"{label}: T {t_reported} vs formula {t_ours}"
    d_t = abs(t_ours - t_toppra) / t_ours
    print(
        f"\n{label}: N = {len(s) - 1}, T_ours = {t_ours:.9f} s, T_toppra = {t_toppra:.9f} s, "
        f"|ΔT|/T = {d_t:.2e}, max|Δṡ|/max ṡ = {d_sdot:.2e}"
    )
    assert d_sdot <= sdot_tol, f"{label}: max |Δṡ| = {d_sdot:.3e}·max ṡ > {sdot_tol}"
    assert d_t <= t_tol, f"{label}: |ΔT|/T = {d_t:.3e} > {t_tol} (ours {t_ours}, toppra {t_toppra})"
    return d_sdot, d_t


def make_tabulated_constraint_class():
    """The tabulated `toppra.constraint.LinearConstraint` (imported lazily so that this module loads without
    toppra)."""
    from toppra.constraint import DiscretizationType, LinearConstraint
    from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate

    class TabulatedLinearConstraint(LinearConstraint):
        """Rows lo ≤ a_i u + b_i x + c_i ≤ hi on a fixed grid, given as tables (one row per constraint).

        Behaves like toppra's `JointTorqueConstraint` (toppra 0.6.10, constraint/joint_torque.py): F = [I; −I],
        g = [hi; −lo] identical at every point, and with `Interpolation` the collocation tables are turned into
        the interpolation ones by `canlinear_colloc_to_interpolate(..., identical=True)`, exactly as
        JointTorqueConstraint does.
        """

        def __init__(self, gridpoints, a, b, c, lo, hi, discretization_scheme):
            super().__init__()
            self.gridpoints = np.array(gridpoints, dtype=float)
            self.a = np.array(a, dtype=float)
            self.b = np.array(b, dtype=float)
            self.c = np.array(c, dtype=float)
            self.lo = np.array(lo, dtype=float)
            self.hi = np.array(hi, dtype=float)
            npts, m = self.a.shape
            if self.b.shape != (npts, m) or self.c.shape != (npts, m):
                raise ValueError("a, b, c must have the same shape (N+1, m)")
            if npts != self.gridpoints.shape[0]:
                raise ValueError(f"tables have {npts} points, the grid {self.gridpoints.shape[0]}")
            if self.lo.shape != (m,) or self.hi.shape != (m,):
                raise ValueError("lo and hi need one entry per row")
            if not (np.all(np.isfinite(self.lo)) and np.all(np.isfinite(self.hi))):
                raise ValueError("only finite bounds are tabulated here")
            self.dof = m
            self.set_discretization_type(discretization_scheme)
            self.identical = True
            self._format_string = f"    Tabulated: {npts} points, {m} rows\n"

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            gridpoints = np.asarray(gridpoints, dtype=float)
            if gridpoints.shape != self.gridpoints.shape or np.max(
                np.abs(gridpoints - self.gridpoints)
            ) > 0.0:
                raise ValueError("the tabulated constraint is only defined on its own grid")
            m = self.dof
            F = np.vstack([np.eye(m), -np.eye(m)])
            g = np.concatenate([self.hi, -self.lo])
            a, b, c = self.a.copy(), self.b.copy(), self.c.copy()
            if self.discretization_type == DiscretizationType.Collocation:
                return a, b, c, F, g, None, None
            if self.discretization_type == DiscretizationType.Interpolation:
                return canlinear_colloc_to_interpolate(
                    a, b, c, F, g, None, None, gridpoints, identical=True
                )
            raise NotImplementedError(self.discretization_type)

    return TabulatedLinearConstraint


def scheme_type(name: str):
    from toppra.constraint import DiscretizationType

    key = name.lower()
    if key == "collocation":
        return DiscretizationType.Collocation
    if key == "interpolation":
        return DiscretizationType.Interpolation
    raise ValueError(f"unknown scheme {name!r}")


def solve_toppra(constraints, path, gridpoints, sd_start=0.0, sd_end=0.0):
    """TOPPRA(seidel, ParametrizeConstAccel) on the given grid; returns (sdd, sd, K) and asserts success."""
    import toppra.algorithm as algo

    inst = algo.TOPPRA(
        constraints,
        path,
        gridpoints=np.asarray(gridpoints, dtype=float),
        solver_wrapper="seidel",
        parametrizer="ParametrizeConstAccel",
    )
    sdd, sd, _v, K = inst.compute_parameterization(sd_start, sd_end, return_data=True)
    code = inst.problem_data.return_code
    if code != algo.ParameterizationReturnCode.Ok or sd is None:
        raise AssertionError(f"toppra failed: {code}")
    return np.asarray(sdd), np.asarray(sd), np.asarray(K)


def dummy_path(dof: int):
    """A geometric path on [0, 1] for the tabulated problems: toppra only needs its interval and dof."""
    import toppra

    ss = np.linspace(0.0, 1.0, 5)
    return toppra.SplineInterpolator(ss, np.outer(ss, np.ones(dof)), bc_type="not-a-knot")


def stage_tables(problem: dict):
    """(grid, a, b, c, lo, hi) from a `tspvc_controller::topp::dump` problem; checks that lo/hi are the same at every
    point and that no speed bound is set (null = none)."""
    grid = np.array(problem["grid"], dtype=float)
    st = problem["stages"]
    a = np.array([x["a"] for x in st], dtype=float)
    b = np.array([x["b"] for x in st], dtype=float)
    c = np.array([x["c"] for x in st], dtype=float)
    lo = [x["lo"] for x in st]
    hi = [x["hi"] for x in st]
    if any(v is None for row in lo + hi for v in row):
        raise ValueError("infinite torque bounds are not tabulated")
    lo = np.array(lo, dtype=float)
    hi = np.array(hi, dtype=float)
    if not (np.all(lo == lo[0]) and np.all(hi == hi[0])):
        raise ValueError("the bounds differ between grid points")
    if any(x["x_max"] is not None for x in st):
        raise ValueError("speed bounds (x_max) are not tabulated here")
    return grid, a, b, c, lo[0], hi[0]

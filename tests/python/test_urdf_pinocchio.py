"""The URDF loader against Pinocchio's own URDF parser (`pin.buildModelFromUrdf`) on two arms of the
`example-robot-data` package: the Panda (its finger joints fixed in place) and the uFactory xArm 7. At 100
random states each, `tspvc model --model FILE.urdf --json` gives the pose and the Jacobian of the chain's tip
frame, J̇q̇, the mass matrix (CRBA), gravity, the nonlinear effects and RNEA as Pinocchio does, to 1e-9
(docs/model.md, "A robot from its URDF")."""

from __future__ import annotations

import json
import site
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

STATES = 100
TOL = 1e-9


def robots_dir() -> Path:
    for sp in site.getsitepackages():
        d = Path(sp) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if d.is_dir():
            return d
    raise RuntimeError("example-robot-data is not installed in this environment (scripts/pyenv.sh)")


def panda_fingers_fixed(tmp: Path) -> Path:
    """example-robot-data's panda.urdf with its two prismatic finger joints fixed in place (the loader, like
    the controller, takes revolute joints only)."""
    text = (robots_dir() / "panda_description" / "urdf" / "panda.urdf").read_text()
    for j in ("panda_finger_joint1", "panda_finger_joint2"):
        text = text.replace(f'name="{j}" type="prismatic"', f'name="{j}" type="fixed"')
    text = text.replace('<mimic joint="panda_finger_joint1"/>', "")
    out = tmp / "panda_fingers_fixed.urdf"
    out.write_text(text)
    return out


# (name, URDF, the tip link the loader picks by default)
CASES = [
    ("panda", lambda tmp: panda_fingers_fixed(tmp), "panda_hand"),
    ("xarm7", lambda tmp: robots_dir() / "xarm_description" / "urdf" / "xarm7.urdf", "link7"),
]


def csv(v) -> str:
    return ",".join(repr(float(x)) for x in v)


@pytest.mark.parametrize("name,urdf,tip", CASES, ids=[c[0] for c in CASES])
def test_the_model_of_a_urdf_equals_pinocchios(run_tspvc, tmp_path, name, urdf, tip):
    path = urdf(tmp_path)
    model = pin.buildModelFromUrdf(str(path))
    assert model.nq == 7, f"{name}: Pinocchio sees {model.nq} joints"
    data = model.createData()
    fid = model.getFrameId(tip)
    assert fid < model.nframes, f"{name}: no frame {tip}"
    rng = np.random.default_rng(13)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    worst = {}
    for k in range(STATES):
        q = rng.uniform(lo, hi)
        dq = rng.uniform(-2.0, 2.0, 7)
        ddq = rng.uniform(-5.0, 5.0, 7)
        r = run_tspvc(
            "model", "--model", path, "--q", csv(q), "--dq", csv(dq), "--ddq", csv(ddq), "--json"
        )
        assert r.returncode == 0, r.stderr
        ours = json.loads(r.stdout)
        pin.forwardKinematics(model, data, q, dq, np.zeros(7))
        pin.updateFramePlacements(model, data)
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        pin.forwardKinematics(model, data, q, dq, np.zeros(7))
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        ref = {
            "tcp_pose": data.oMf[fid].homogeneous,
            "jacobian": J,
            "jdot_qdot": np.concatenate([acc.linear, acc.angular]),
            "mass_matrix": M,
            "gravity": pin.computeGeneralizedGravity(model, data, q),
            "nonlinear": pin.nonLinearEffects(model, data, q, dq),
            "tau": pin.rnea(model, data, q, dq, ddq),
        }
        for key, want in ref.items():
            got = np.array(ours[key], dtype=float)
            assert got.shape == np.shape(want), f"{name} {key}: shape {got.shape}"
            d = float(np.max(np.abs(got - want)))
            worst[key] = max(worst.get(key, 0.0), d)
            assert d < TOL, f"{name} state {k} {key}: {d:.3e}\nq = {q.tolist()}"
    print(f"{name}: worst differences " + ", ".join(f"{k} {v:.1e}" for k, v in worst.items()))

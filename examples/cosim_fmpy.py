#!/usr/bin/env python3
"""Co-simulate tspvc_controller.fmu against panda_plant.fmu with fmpy's FMU2Slave and print the study's
metrics of the run.

    scripts/build-fmus.sh                      # builds target/fmu/{tspvc_controller,panda_plant}.fmu
    .venv/bin/python examples/cosim_fmpy.py    # the paper's circle, Controller 3 + PVC (the defaults)
    .venv/bin/python examples/cosim_fmpy.py --set controller=1 --set k_gamma=3000 --plant-set mass_scale=1.1

Each tick of dt = 1 ms: the plant's outputs at t (q, dq, p_e, quat_e, v_e, w_e) go to the controller's
inputs of the same names, the controller steps [t, t + dt] and holds its torque tau, which goes to the
plant's input tau, and the plant steps [t, t + dt]. The plant starts at rest at the controller's planned
start configuration q_start. The run stops as tspvc's own closed loop does: 100 ticks after s = 1, or
after 5 T_nom on the path clock.

Metrics (the columns of the paper's Table I): T (traversal time from the path clock's start to s = 1),
dP = (T - T_nom) / T_nom, RMSE and maximum of the position error |p_d - p_e| (mm) and of the orientation
error angle between R_d and R_e (rad) over the path ticks, and the path ticks with a commanded torque beyond
a limit.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DIR = REPO / "target" / "fmu"

# The controller's inputs, fed from the plant's outputs of the same names: (name, width).
MEASUREMENT = [("q", 7), ("dq", 7), ("p_e", 3), ("quat_e", 4), ("v_e", 3), ("w_e", 3)]
TAIL_TICKS = 100  # ticks recorded after s = 1 (tspvc_plant_sim::run::RunLimits::default())
TIME_FACTOR = 5.0  # the path must be done within 5 T_nom
SETTLE_MAX_TIME = 2.0  # the controller's default settle_max_time (s)


class Fmu:
    """One FMU: its model description, unpacked folder and variables by name."""

    def __init__(self, path: Path):
        self.path = Path(path)
        if not self.path.is_file():
            sys.exit(f"{self.path} does not exist: build the FMUs with scripts/build-fmus.sh")
        self.md = read_model_description(str(self.path))
        self.unzipdir = extract(str(self.path))
        self.vars = {v.name: v for v in self.md.modelVariables}

    def vr(self, name: str) -> int:
        return self.vars[name].valueReference

    def vrs(self, name: str, n: int) -> list[int]:
        return [self.vr(f"{name}[{i}]") for i in range(1, n + 1)]

    def slave(self, instance_name: str) -> FMU2Slave:
        return FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self.unzipdir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )

    def set(self, s: FMU2Slave, name: str, value) -> None:
        """Sets a parameter by name, converting a text value by the variable's type."""
        v = self.vars[name]
        if v.type == "Real":
            s.setReal([v.valueReference], [float(value)])
        elif v.type == "Integer":
            s.setInteger([v.valueReference], [int(value)])
        elif v.type == "Boolean":
            b = value if isinstance(value, bool) else str(value).lower() in ("1", "true", "yes")
            s.setBoolean([v.valueReference], [b])
        else:
            s.setString([v.valueReference], [str(value)])


def quat_angle(q_e: np.ndarray, q_d: np.ndarray) -> float:
    """2 atan2(|eps|, |eta|) of q_e^-1 q_d: the angle between two orientations (unit quaternions w, x, y, z)."""
    w1, v1 = q_e[0], q_e[1:]
    w2, v2 = q_d[0], q_d[1:]
    w = w1 * w2 + v1 @ v2
    v = w1 * v2 - w2 * v1 - np.cross(v1, v2)
    return 2.0 * math.atan2(float(np.linalg.norm(v)), abs(float(w)))


def cosimulate(
    controller_fmu: Path = DEFAULT_DIR / "tspvc_controller.fmu",
    plant_fmu: Path = DEFAULT_DIR / "panda_plant.fmu",
    controller_params: dict | None = None,
    plant_params: dict | None = None,
    max_ticks: int | None = None,
) -> dict:
    """Runs the closed loop; returns every tick's signals (numpy arrays), T_nom, dt, q_start and loop_s, the
    wall time of the tick loop (unpacking, instantiation and planning excluded)."""
    ctrl_f, plant_f = Fmu(controller_fmu), Fmu(plant_fmu)
    ctrl, plant = ctrl_f.slave("controller"), plant_f.slave("plant")

    ctrl.instantiate()
    ctrl.setupExperiment(startTime=0.0)
    for k, v in (controller_params or {}).items():
        ctrl_f.set(ctrl, k, v)
    ctrl.enterInitializationMode()
    ctrl.exitInitializationMode()  # plans the path (IK + TOPP)
    t_nom = ctrl.getReal([ctrl_f.vr("T_nom")])[0]
    dt = ctrl.getReal([ctrl_f.vr("dt")])[0]
    q_start = ctrl.getReal(ctrl_f.vrs("q_start", 7))

    plant.instantiate()
    plant.setupExperiment(startTime=0.0)
    plant.setReal(plant_f.vrs("q0", 7), q_start)
    for k, v in (plant_params or {}).items():
        plant_f.set(plant, k, v)
    plant.enterInitializationMode()
    plant.exitInitializationMode()

    y_vrs = [vr for n, k in MEASUREMENT for vr in plant_f.vrs(n, k)]
    u_vrs = [vr for n, k in MEASUREMENT for vr in ctrl_f.vrs(n, k)]
    tau_out = ctrl_f.vrs("tau", 7)
    diag_names = ["s", "s_dot", "gamma", "torque_excess", "t_end"]
    diag_vrs = [ctrl_f.vr(n) for n in diag_names]
    pd_vrs, qd_vrs = ctrl_f.vrs("p_d", 3), ctrl_f.vrs("quat_d", 4)
    phase_vr = [ctrl_f.vr("phase")]
    tau_in = plant_f.vrs("tau", 7)

    max_path = math.ceil(TIME_FACTOR * t_nom / dt)
    max_settle = math.ceil(SETTLE_MAX_TIME / dt) + 1
    rec = {k: [] for k in ["tau", "phase", "p_e", "quat_e", "p_d", "quat_d", *diag_names]}
    settle = path = tail = 0
    t = 0.0
    t_loop = time.perf_counter()
    while True:
        y = plant.getReal(y_vrs)  # the plant at t
        ctrl.setReal(u_vrs, y)
        ctrl.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        tau = ctrl.getReal(tau_out)  # held over [t, t + dt]
        phase = ctrl.getInteger(phase_vr)[0]
        plant.setReal(tau_in, tau)
        plant.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        t += dt
        rec["tau"].append(tau)
        rec["phase"].append(phase)
        rec["p_e"].append(y[14:17])
        rec["quat_e"].append(y[17:21])
        rec["p_d"].append(ctrl.getReal(pd_vrs))
        rec["quat_d"].append(ctrl.getReal(qd_vrs))
        for n, v in zip(diag_names, ctrl.getReal(diag_vrs)):
            rec[n].append(v)
        settle += phase == 0
        path += phase == 1
        tail += phase == 2
        if tail >= TAIL_TICKS or path >= max_path or settle > max_settle:
            break
        if max_ticks is not None and len(rec["tau"]) >= max_ticks:
            break

    loop_s = time.perf_counter() - t_loop
    for s in (ctrl, plant):
        s.terminate()
        s.freeInstance()
    out = {k: np.array(v) for k, v in rec.items()}
    out.update(t_nom=t_nom, dt=dt, q_start=np.array(q_start), loop_s=loop_s)
    return out


def metrics(run: dict) -> dict:
    """The study's metrics of a run, as tspvc_plant_sim::run::run computes them, under the names of the
    project's JSON files (the paper's T and dP)."""
    on_path = run["phase"] == 1
    n = max(int(on_path.sum()), 1)
    ep = np.linalg.norm(run["p_d"] - run["p_e"], axis=1)[on_path]
    ea = np.array(
        [quat_angle(qe, qd) for qe, qd in zip(run["quat_e"][on_path], run["quat_d"][on_path])]
    )
    completed = bool(run["t_end"][-1] > 0.0)
    t = float(run["t_end"][-1]) if completed else n * run["dt"]
    return {
        "completed": completed,
        "T": t,
        "dP": (t - run["t_nom"]) / run["t_nom"],
        "rmse_pos_mm": math.sqrt(float((ep**2).sum()) / n) * 1e3,
        "emax_pos_mm": float(ep.max(initial=0.0)) * 1e3,
        "rmse_angle_rad": math.sqrt(float((ea**2).sum()) / n),
        "emax_angle_rad": float(ea.max(initial=0.0)),
        "torque_violation_ticks": int((run["torque_excess"][on_path] > 1e-9).sum()),
        "ticks": int(on_path.sum()),
        "settle_ticks": int((run["phase"] == 0).sum()),
        "min_gamma": float(run["gamma"][on_path].min(initial=1.0)),
    }


def _pairs(items: list[str]) -> dict:
    out = {}
    for it in items:
        k, sep, v = it.partition("=")
        if not sep:
            sys.exit(f"--set expects name=value, got {it!r}")
        out[k] = v
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--controller-fmu", type=Path, default=DEFAULT_DIR / "tspvc_controller.fmu")
    ap.add_argument("--plant-fmu", type=Path, default=DEFAULT_DIR / "panda_plant.fmu")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a controller parameter, e.g. controller=1, k_gamma=3000, circle_radius=0.15")
    ap.add_argument("--plant-set", action="append", default=[], metavar="NAME=VALUE",
                    help="a plant parameter, e.g. mass_scale=1.1")
    ap.add_argument("--json", type=Path, help="write the metrics and every tick's torque to this file")
    ap.add_argument("--time", type=int, default=0, metavar="N",
                    help="also time N more co-simulations and print the median time of the tick loop")
    a = ap.parse_args(argv)

    t0 = time.perf_counter()
    run = cosimulate(a.controller_fmu, a.plant_fmu, _pairs(a.set), _pairs(a.plant_set))
    wall = time.perf_counter() - t0
    m = metrics(run)
    print(f"co-simulation of {len(run['tau'])} ticks of {run['dt'] * 1e3:g} ms in {wall:.3f} s, "
          f"{run['loop_s']:.3f} s of it the tick loop (T_nom = {run['t_nom']:.4f} s)")
    print(f"  T = {m['T']:.4f} s   dP = {100 * m['dP']:+.2f} %   completed = {m['completed']}")
    print(f"  position error: RMSE = {m['rmse_pos_mm']:.3f} mm, e_max = {m['emax_pos_mm']:.3f} mm")
    print(f"  angle error:    RMSE = {m['rmse_angle_rad']:.5f} rad, e_max = {m['emax_angle_rad']:.5f} rad")
    print(f"  torque-violation ticks: {m['torque_violation_ticks']} of {m['ticks']} path ticks")
    loops = []
    for _ in range(a.time):
        loops.append(cosimulate(a.controller_fmu, a.plant_fmu, _pairs(a.set), _pairs(a.plant_set))["loop_s"])
    med = sorted(loops)[len(loops) // 2] if loops else None
    if loops:
        print(f"  median tick-loop time of {len(loops)} more co-simulations: {med:.4f} s "
              f"({1e6 * med / len(run['tau']):.1f} us per tick)")
    if a.json:
        doc = {"metrics": m, "ticks": len(run["tau"]), "wall_s": wall, "loop_s": run["loop_s"],
               "median_loop_s": med, "t_nom": run["t_nom"],
               "tau": run["tau"].tolist(), "phase": run["phase"].tolist()}
        a.json.write_text(json.dumps(doc))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Closed-loop benchmark of the B1 + Z1 whole-body QP controller in MuJoCo.

Rows: random command tracking (seeded), robustness (push, mass and friction mismatch,
payload, actuation delay), reach per height (whole body vs ``non_full_body``), and the
closed loop's real-time factor. Prints a markdown table and writes
``benchmarks/results/wbc_tracking.{json,md}`` atomically.

    python benchmarks/bench_wbc_tracking.py [--seconds 60] [--seed 0] [--quick]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import shlex
import sys
import tempfile
import time
from collections import deque
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from robots import b1z1
from robots.b1z1 import constants as c
from robots.b1z1.wbc import B1Z1WholeBodyController

RESULTS = Path(__file__).resolve().parent / "results"
#: overrides of the controller's configuration (``--solver``)
CONTROLLER_OPTIONS: dict = {}


def _scene():
    model = b1z1.build_scene("plane", 0.0, None, seed=0).model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(c.STAND_KEY).id)
    mujoco.mj_forward(model, data)
    return model, data


class Run:
    """One closed-loop run with metric accumulation."""

    def __init__(self, non_full_body: bool = False, delay_steps: int = 0, model_edit=None):
        self.model, self.data = _scene()
        if model_edit is not None:
            model_edit(self.model)
            mujoco.mj_setConst(self.model, self.data)  # uses data as scratch: reset again
            mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key(c.STAND_KEY).id)
            mujoco.mj_forward(self.model, self.data)
        self.wbc = B1Z1WholeBodyController(
            self.model, non_full_body=non_full_body, **CONTROLLER_OPTIONS
        )
        self.ctl = self.wbc.controller
        self.site = self.model.site(c.GRIPPER_STATOR_FRAME).id
        self.base = self.model.body(c.BASE_BODY).id
        self.buffer: deque = deque([np.zeros(self.model.nu)] * delay_steps)
        self.fell = False
        self.qp_failures = 0
        self.relaxed_ticks = 0
        self.failing_ticks = 0  # consecutive
        self.max_torque_ratio = 0.0
        self.max_pitch = 0.0
        self.tick_time = 0.0
        self.sim_time = 0.0
        self.limits = self.model.actuator_ctrlrange[:, 1]

    def step(self, push: np.ndarray | None = None) -> None:
        """Run one controller tick and one physics step (``push``: force [N] on the base)."""
        m, d = self.model, self.data
        t0 = time.perf_counter()
        out = self.wbc.step(d)
        self.tick_time += time.perf_counter() - t0
        self.relaxed_ticks += out.relaxed > 0
        if out.status != "ok":
            self.qp_failures += 1
            self.failing_ticks += 1
        else:
            self.failing_ticks = 0
        self.max_torque_ratio = max(
            self.max_torque_ratio, float(np.max(np.abs(out.tau) / self.limits))
        )
        if self.buffer:
            self.buffer.append(d.ctrl.copy())
            d.ctrl[:] = self.buffer.popleft()
        if push is not None:
            d.xfrc_applied[self.base, :3] = push
        t0 = time.perf_counter()
        mujoco.mj_step(m, d)
        self.sim_time += time.perf_counter() - t0
        d.xfrc_applied[self.base, :3] = 0.0
        rot = d.xmat[self.base].reshape(3, 3)
        self.max_pitch = max(self.max_pitch, float(np.degrees(np.arcsin(-rot[2, 0]))))
        if d.xpos[self.base, 2] < 0.25 or rot[2, 2] < 0.5:
            self.fell = True

    @property
    def done(self) -> bool:
        """Stop the row: fallen, or the QP failing for 50 ticks in a row (safe command)."""
        return self.fell or self.failing_ticks > 50

    def base_velocity(self) -> tuple[float, float]:
        """Forward velocity [m/s] in the base frame and yaw rate [rad/s]."""
        rot = self.data.xmat[self.base].reshape(3, 3)
        return float((rot.T @ self.data.qvel[:3])[0]), float(self.data.qvel[5])

    def ee_errors(self) -> tuple[float, float]:
        """Position [m] and orientation [rad] error against the controller's reference."""
        ref = self.ctl.ee.target
        pos = self.data.site_xpos[self.site]
        rot = self.data.site_xmat[self.site].reshape(3, 3)
        return (
            float(np.linalg.norm(ref.translation - pos)),
            float(np.linalg.norm(pin.log3(ref.rotation @ rot.T))),
        )


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else float("nan")


def tracking(seconds: float, seed: int, segment: float = 4.0, **run_kw) -> dict:
    """Random command segments: half standing with EE targets, half walking.

    EE targets: 0.55-0.7 m ahead, +-0.15 m lateral, 0.5-0.85 m high in the heading frame,
    the gripper pitched down by :func:`reach_pitch` (level from 0.8 m up).
    """
    rng = np.random.default_rng(seed)
    run = Run(**run_kw)
    dt = run.model.opt.timestep
    vx_err, wz_err, ee_stand, ee_walk, rot_stand, rot_walk = [], [], [], [], [], []
    n_seg = int(seconds / segment)
    for k in range(n_seg):
        walking = k % 2 == 1
        vx = float(rng.uniform(-0.6, 0.6)) if walking else 0.0
        wz = float(rng.uniform(-1.0, 1.0)) if walking else 0.0
        p = np.array([rng.uniform(0.55, 0.7), rng.uniform(-0.15, 0.15), rng.uniform(0.5, 0.85)])
        target = pin.SE3(pin.rpy.rpyToMatrix(0.0, reach_pitch(p[2]), 0.0), p)
        run.ctl.set_command(v_x=vx, yaw_rate=wz, ee_target=target)
        for i in range(int(segment / dt)):
            run.step()
            if i * dt < 1.5:  # settle after each command change
                continue
            pe, re = run.ee_errors()
            if run.done:
                break
            if walking:
                v, w = run.base_velocity()
                vx_err.append(v - vx)
                wz_err.append(w - wz)
                ee_walk.append(pe)
                rot_walk.append(re)
            else:
                ee_stand.append(pe)
                rot_stand.append(re)
        if run.done:
            break
    return {
        "forward_rmse_mps": _rms(vx_err),
        "yaw_rmse_radps": _rms(wz_err),
        "ee_pos_err_stand_mm": 1e3 * _rms(ee_stand),
        "ee_pos_err_walk_mm": 1e3 * _rms(ee_walk),
        "ee_rot_err_stand_deg": float(np.degrees(_rms(rot_stand))),
        "ee_rot_err_walk_deg": float(np.degrees(_rms(rot_walk))),
        "fell": run.fell,
        "qp_failures": run.qp_failures,
        "qp_relaxed_ticks": run.relaxed_ticks,
        "aborted_qp_failing": run.failing_ticks > 50,
        "qp_failure_handling": "infeasible: re-solved with state bounds relaxed "
        "(qp_relaxed_ticks); still failing: safe command (joint PD + nonlinear effects), "
        "status reported",
        "peak_torque_over_limit": max(0.0, run.max_torque_ratio - 1.0),
        "max_pitch_deg": run.max_pitch,
        "controller_tick_us": 1e6 * run.tick_time / max(1, int(seconds / dt)),
    }


def walk_row(seconds: float, push_at: float | None = None, **run_kw) -> dict:
    """Walk at 0.4 m/s and 0.3 rad/s; optional 150 N lateral push for 0.2 s."""
    run = Run(**run_kw)
    dt = run.model.opt.timestep
    vx_err, ee = [], []
    for i in range(int(seconds / dt)):
        t = i * dt
        run.ctl.set_command(v_x=0.4 if t > 0.5 else 0.0, yaw_rate=0.3 if t > 0.5 else 0.0)
        push = None
        if push_at is not None and push_at <= t < push_at + 0.2:
            push = np.array([0.0, 150.0, 0.0])
        run.step(push)
        if t > 2.0:
            vx_err.append(run.base_velocity()[0] - 0.4)
            ee.append(run.ee_errors()[0])
        if run.done:
            break
    return {
        "forward_rmse_mps": _rms(vx_err),
        "ee_pos_err_walk_mm": 1e3 * _rms(ee),
        "fell": run.fell,
        "qp_failures": run.qp_failures,
        "qp_relaxed_ticks": run.relaxed_ticks,
        "aborted_qp_failing": run.failing_ticks > 50,
        "realtime_factor": seconds / max(run.tick_time + run.sim_time, 1e-9),
    }


def payload_row(mass: float = 3.0) -> dict:
    """Standing EE sag with an unmodelled payload in the gripper."""

    def add_payload(model):
        body = model.body(c.EE_FRAME).id
        model.body_mass[body] += mass

    run = Run(model_edit=add_payload)
    target = pin.SE3(np.eye(3), np.array([0.6, 0.0, 0.7]))
    run.ctl.set_command(ee_target=target)
    for _ in range(int(4.0 / run.model.opt.timestep)):
        run.step()
        if run.done:
            break
    sag = float(target.translation[2] - run.data.site_xpos[run.site][2])
    return {
        "payload_kg": mass,
        "ee_sag_mm": 1e3 * sag,
        "ee_pos_err_stand_mm": 1e3
        * float(np.linalg.norm(target.translation - run.data.site_xpos[run.site])),
        "fell": run.fell,
        "qp_failures": run.qp_failures,
        "aborted_qp_failing": run.failing_ticks > 50,
    }


def reach_pitch(z: float) -> float:
    """EE target pitch [rad] (gripper tilted down) for a target ``z`` [m] above the ground.

    Level at 0.8 m and up, 0.6 rad at 0.56 m and below: a level gripper near the ground
    would need the wrist on the ground, and near shoulder height it would need the arm
    folded into its joint limits.
    """
    return min(0.6, max(0.0, 2.5 * (0.8 - z)))


def reach_rows(quick: bool) -> list[dict]:
    heights = [0.05, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0] if not quick else [0.1, 0.6, 1.0]
    rows = []
    for nfb in (False, True):
        for z in heights:
            best = None
            for x in (0.55, 0.65, 0.75):
                run = Run(non_full_body=nfb)
                rot = pin.rpy.rpyToMatrix(0.0, reach_pitch(z), 0.0)
                target = pin.SE3(rot, np.array([x, 0.0, z]))
                run.ctl.set_command(ee_target=target)
                for _ in range(int(3.0 / run.model.opt.timestep)):
                    run.step()
                    if run.done:
                        break
                err = float(np.linalg.norm(target.translation - run.data.site_xpos[run.site]))
                row = {
                    "mode": "non_full_body" if nfb else "whole_body",
                    "height_m": z,
                    "x_m": x,
                    "ee_pitch_rad": reach_pitch(z),
                    "err_mm": 1e3 * err,
                    "max_pitch_deg": run.max_pitch,
                    "fell": run.fell,
                    "qp_failures": run.qp_failures,
                    "qp_relaxed_ticks": run.relaxed_ticks,
                }
                if best is None or (not row["fell"], -row["err_mm"]) > (
                    not best["fell"],
                    -best["err_mm"],
                ):
                    best = row
            rows.append(best)
    return rows


def _write(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=60.0, help="tracking duration [s]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quick", action="store_true", help="shorter rows (smoke run)")
    p.add_argument("--solver", choices=("proxqp", "daqp"), default=None, help="QP solver")
    p.add_argument("--out-dir", type=Path, default=RESULTS, help="where the results go")
    a = p.parse_args()
    if a.solver is not None:
        CONTROLLER_OPTIONS["solver"] = a.solver
    walk_s = 4.0 if a.quick else 10.0
    rows: dict[str, dict] = {}
    rows["tracking (random commands)"] = tracking(a.seconds, a.seed)
    rows["walk 0.4 m/s, 0.3 rad/s"] = walk_row(walk_s)
    rows["+ 150 N lateral push, 0.2 s"] = walk_row(walk_s, push_at=2.5)

    def mass(scale):
        def edit(model):
            model.body_mass[model.body(c.BASE_BODY).id] *= scale
            model.body_inertia[model.body(c.BASE_BODY).id] *= scale

        return edit

    def friction(model):
        model.geom_friction[:, 0] = np.minimum(model.geom_friction[:, 0], 0.4)

    rows["trunk mass +20% (unknown)"] = walk_row(walk_s, model_edit=mass(1.2))
    rows["trunk mass -20% (unknown)"] = walk_row(walk_s, model_edit=mass(0.8))
    rows["floor friction 0.4"] = walk_row(walk_s, model_edit=friction)
    rows["5 ms actuation delay (3 steps)"] = walk_row(walk_s, delay_steps=3)
    rows["3 kg payload in the gripper"] = payload_row()
    reach = reach_rows(a.quick)
    meta = {
        "command": shlex.join(sys.orig_argv),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": {
            "processor": platform.processor() or platform.machine(),
            "cpu_count": os.cpu_count(),
            "platform": platform.platform(),
            "python": platform.python_version(),
            "mujoco": mujoco.__version__,
            "pinocchio": pin.__version__,
            "loadavg": list(os.getloadavg()),
        },
        "goals": {
            "forward_rmse_mps": 0.02,
            "yaw_rmse_radps": 0.03,
            "ee_stand_mm": 2.0,
            "ee_walk_mm": 5.0,
            "falls": 0,
            "payload_sag_mm": 10.0,
            "realtime_factor": 20.0,
        },
    }
    lines = [
        "# wbc_qp closed-loop benchmark (B1 + Z1, MuJoCo, 2 ms step, controller 500 Hz)",
        "",
        f"- command: `{meta['command']}`",
        f"- date: {meta['date']}",
        f"- machine: {meta['machine']}",
        "",
        "| row | metrics |",
        "|---|---|",
    ]
    for name, r in rows.items():
        cells = ", ".join(
            f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in r.items()
        )
        lines.append(f"| {name} | {cells} |")
    lines += [
        "",
        "Reach (best x in 0.55-0.75 m ahead of the base origin, 3 s hold; EE target "
        "pitched down by min(0.6, 2.5 (0.8 - z)) rad, see reach_pitch):",
        "",
        "| mode | height [m] | x [m] | error [mm] | max pitch [deg] | fell |",
        "|---|---:|---:|---:|---:|---|",
    ]
    for r in reach:
        lines.append(
            f"| {r['mode']} | {r['height_m']:.2f} | {r['x_m']:.2f} | "
            f"{r['err_mm']:.1f} | {r['max_pitch_deg']:.1f} | {r['fell']} |"
        )
    lines.append("")
    md = "\n".join(lines)
    print(md)
    a.out_dir.mkdir(parents=True, exist_ok=True)
    _write(
        a.out_dir / "wbc_tracking.json",
        json.dumps({**meta, "rows": rows, "reach": reach}, indent=2),
    )
    _write(a.out_dir / "wbc_tracking.md", md)


if __name__ == "__main__":
    main()

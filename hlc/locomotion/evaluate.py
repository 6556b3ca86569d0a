"""Command tracking of any low level on seeded command sequences (walk tests, benchmarks).

:func:`track` runs a :class:`~hlc.lowlevel.base.LowLevel` through a list of
:class:`Segment` commands in its own scene and reports forward / yaw velocity RMSE
(after each segment's first :data:`SETTLE` seconds), end-effector error to the backend's
target, falls, actuator torque and energy, and compute time per simulated second.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from hlc.env.randomization import EpisodeParams, randomized_model
from hlc.lowlevel.base import LowLevel, LowLevelCommand

#: Seconds after a command change left out of the velocity errors.
SETTLE = 1.0


@dataclass(frozen=True)
class Segment:
    """One constant command: duration [s], forward velocity [m/s], yaw rate [rad/s]."""

    duration: float
    v_x: float = 0.0
    yaw_rate: float = 0.0
    push: tuple[float, float] = (0.0, 0.0)
    """Horizontal force [N] on the trunk during the segment's first 0.15 s."""
    ee_velocity: tuple[float, ...] = (0.0,) * 6
    """EE target velocity in the command frame, [m/s] x3 and [rad/s] x3 (sent as EE deltas)."""


def reach_segments(direction: tuple[float, float, float], seconds: float = 4.0) -> list[Segment]:
    """Stand 1 s, move the EE target by ``direction`` [m] over ``seconds``, hold 3 s."""
    v = tuple(float(x) / seconds for x in direction) + (0.0, 0.0, 0.0)
    return [Segment(1.0), Segment(seconds, ee_velocity=v), Segment(3.0)]


def chatter_segments(seed: int, total: float, period: float = 0.1) -> list[Segment]:
    """Return ``total`` seconds of commands redrawn every ``period`` (a high level's way).

    Velocities uniform over the command ranges (v_x in [-0.6, 0.6] m/s, yaw rate in
    [-1, 1] rad/s), EE deltas uniform up to the high level's bounds (+-2 cm, +-0.06 rad
    per 0.1 s), as an untrained or bang-bang policy sends.
    """
    rng = np.random.default_rng(seed)
    bound = np.array([0.02, 0.02, 0.02, 0.06, 0.06, 0.06]) / 0.1
    out = []
    for _ in range(round(total / period)):
        v, w = float(rng.uniform(-0.6, 0.6)), float(rng.uniform(-1.0, 1.0))
        ee = tuple(float(x) for x in rng.uniform(-1, 1, 6) * bound)
        out.append(Segment(period, v, w, ee_velocity=ee))
    return out


def random_segments(seed: int, total: float, push: float = 0.0) -> list[Segment]:
    """Return a seeded command sequence of ``total`` seconds (2-4 s segments)."""
    rng = np.random.default_rng(seed)
    out, t = [], 0.0
    while t < total:
        d = float(min(rng.uniform(2.0, 4.0), total - t))
        kind = rng.integers(4)  # stand, walk, turn, both
        v = float(rng.uniform(-0.5, 0.5)) if kind in (1, 3) else 0.0
        w = float(rng.uniform(-0.8, 0.8)) if kind in (2, 3) else 0.0
        ang = rng.uniform(-np.pi, np.pi)
        p = (push * np.cos(ang), push * np.sin(ang)) if push else (0.0, 0.0)
        out.append(Segment(d, v, w, (float(p[0]), float(p[1]))))
        t += d
    return out


def track(
    lowlevel: LowLevel,
    segments: list[Segment],
    terrain: str = "plane",
    seed: int = 0,
    friction_scale: float = 1.0,
    mass_scale: float = 1.0,
    step: float = 0.1,
) -> dict:
    """Run ``segments`` on ``lowlevel`` in its ``terrain`` scene; return the metrics.

    Stops at a fall (``falls`` 1, the remaining time not simulated). ``friction_scale``
    and ``mass_scale`` change the simulated robot only (model mismatch for the
    controllers).
    """
    scene = lowlevel.build_scene(terrain, 0.0, None, seed)
    model = randomized_model(scene, EpisodeParams(friction_scale, mass_scale, (0.0, 0.0, 0.0), 0.0))
    data = mujoco.MjData(model)
    mujoco.mj_setConst(model, data)
    lowlevel.bind(dataclasses.replace(scene, model=model))
    lowlevel.reset(data, (0.0, 0.0, 0.0))
    base = model.body("base").id
    ev, ew, ee, tau_sq, energy = [], [], [], [], 0.0
    t, fell, compute = 0.0, False, 0.0
    statuses: dict[str, int] = {}
    for seg in segments:
        t_seg = 0.0
        ee_vel = np.asarray(seg.ee_velocity, dtype=float)
        while t_seg < seg.duration - 1e-9 and not fell:
            dt = min(step, seg.duration - t_seg)
            cmd = LowLevelCommand(ee_vel * dt, v_x=seg.v_x, yaw_rate=seg.yaw_rate)
            data.xfrc_applied[base, :2] = seg.push if t_seg < 0.15 else (0.0, 0.0)
            q0 = data.qpos.copy()
            t0 = time.perf_counter()
            st = lowlevel.step(data, cmd, dt)
            compute += time.perf_counter() - t0
            statuses[st.status] = statuses.get(st.status, 0) + 1
            t_seg += dt
            t += dt
            f = data.actuator_force
            tau_sq.append(float(np.mean(f**2)))
            # mechanical work of the joints over the step (|tau . dq|), an energy proxy
            dq = (data.qpos - q0)[model.jnt_qposadr[model.actuator_trnid[:, 0]]]
            energy += float(np.abs(f * dq).sum())
            if t_seg > SETTLE:
                lin, ang = lowlevel.base_velocity(data)
                ev.append(lin[0] - seg.v_x)
                ew.append(ang[2] - seg.yaw_rate)
                if not ee_vel.any():  # EE error once the target holds still
                    p, _ = lowlevel.ee_pose(data)
                    ee.append(float(np.linalg.norm(p - lowlevel.ee_target()[0])))
            fell = lowlevel.fallen(data)
        if fell:
            break
    return {
        "seconds": t,
        "falls": int(fell),
        "v_x_rmse": float(np.sqrt(np.mean(np.square(ev)))) if ev else float("nan"),
        "yaw_rmse": float(np.sqrt(np.mean(np.square(ew)))) if ew else float("nan"),
        "ee_error_mean": float(np.mean(ee)) if ee else float("nan"),
        "torque_rms": float(np.sqrt(np.mean(tau_sq))) if tau_sq else float("nan"),
        "energy_j_per_s": energy / t if t else float("nan"),
        "compute_s_per_sim_s": compute / t if t else float("nan"),
        "statuses": statuses,
    }

"""Time the whole-body QP controller on the B1 + Z1, and its differential IK against pink.

    python benchmarks/bench_wbc.py            # --help for the options

In one run it measures:

1. **Inverse dynamics** (``LeggedManipulatorController.compute``) on the MuJoCo B1 + Z1
   scene, walking (``v_x`` 0.4 m/s and ``yaw_rate`` 0.5 rad/s after 0.5 s, sent at
   50 Hz) and standing (4 contacts, EE target held). Each tick is split into ``RobotModel.update``,
   ``InverseDynamicsQP.build`` and ``ProxQPSolver.solve``; the total is ``compute``.
   ``mj_step`` runs between ticks, untimed. Timers are wrapped around the *instances'*
   methods (attributes set on the objects), the library is not modified.
2. **Differential IK** (``DifferentialIKQP``: EE frame task, base task, posture, the 4 feet
   as point-contact equalities) over a sequence of moving EE targets, ``q`` integrated
   with ``pinocchio.integrate``: update + build + solve per tick.
3. **pink** (if importable) on the same robot, equivalent tasks and the same targets,
   with the ``daqp`` and ``proxqp`` backends: ``Configuration.update`` + ``solve_ik``.
4. **Solvers on the recorded ID QPs**: the persistent warm-started ``ProxQPSolver``
   against a one-shot ``proxsuite.proxqp.dense.solve`` and ``qpsolvers`` + ``daqp``.
5. **Fixed-base arms** (``ArmController.compute``, the arms of ``robots.arms``) tracking
   a moving EE pose in MuJoCo under torque control: compute time and tracking error.

Part 1 also runs the walking case on the pure-numpy reference path
(``wbc_qp._compiled.reference_path``), so the compiled path's speed-up is measured in
the same run; with ``--baseline REV`` also another commit's walking tick (its own
``bench_wbc.id_tick`` at its defaults, from a temporary worktree, in a subprocess), for
the speed-up over that commit on this machine.

Results go to ``<out_dir>/wbc.json`` and ``<out_dir>/wbc.md``, written atomically.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import json
import logging
import math
import os
import platform
import shlex
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import tyro

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench_sim's load helpers

from bench_sim import OtherLoad, wait_for_idle  # noqa: E402
from machine import code_state, cpu_name, package_version  # noqa: E402
from worktrees import checkouts, resolve  # noqa: E402

from robots import arms, b1z1  # noqa: E402
from robots.b1z1.wbc import B1Z1WholeBodyController  # noqa: E402
from robots.bridge import StateBridge  # noqa: E402
from wbc_qp import _compiled  # noqa: E402
from wbc_qp.constraints.point_contact import PointContact  # noqa: E402
from wbc_qp.controllers import ArmController  # noqa: E402
from wbc_qp.controllers._legged_lane import LeggedLane  # noqa: E402
from wbc_qp.controllers.legged_config import LeggedManipulatorConfig  # noqa: E402
from wbc_qp.formulations import DifferentialIKQP  # noqa: E402
from wbc_qp.formulations.qp_problem import QPProblem  # noqa: E402
from wbc_qp.model import RobotModel  # noqa: E402
from wbc_qp.solvers._proxsuite import BUILD, proxsuite  # noqa: E402 (before qpsolvers)
from wbc_qp.solvers.daqp_solver import DaqpSolver  # noqa: E402
from wbc_qp.solvers.proxqp_solver import ProxQPSolver  # noqa: E402
from wbc_qp.solvers.qpsolvers_solver import QpsolversSolver, qpsolvers  # noqa: E402
from wbc_qp.tasks.base_task import BaseTask  # noqa: E402
from wbc_qp.tasks.frame_task import FrameTask  # noqa: E402
from wbc_qp.tasks.posture_task import PostureTask  # noqa: E402

try:
    import pink
    import pink.tasks

    PINK_ERROR = ""
except ImportError as exc:  # the pink rows are skipped
    pink = None
    PINK_ERROR = f"pink is not importable ({exc}); `pip install pin-pink`"

#: Targets, medians while walking: update + build + solve in [us], the whole ``compute``
#: tick in [us], and the closed loop's real-time factor (MuJoCo at 500 Hz, one process).
TARGET_TICK_US = 150.0
TARGET_COMPUTE_US = 200.0
TARGET_REALTIME_FACTOR = 8.0
#: Target: our differential IK's tick (DaqpSolver) over pink's (daqp), same run.
TARGET_PINK_RATIO = 0.5
#: Target: ``ArmController.compute`` median in [us], default solver, every arm.
TARGET_ARM_US = 60.0
#: The fixed-base arms of part 5 (``robots.arms``).
ARMS = ("panda", "ur5", "z1")
#: The controller's solvers, each timed in the closed loop.
SOLVERS = ("proxqp", "daqp")
EE_FRAME, BASE_FRAME = "gripperStator", "trunk"
#: Differential-IK weights and gains (as in tests/wbc_qp/test_qp.py), shared with pink.
IK_EE_WEIGHT, IK_EE_ROT_WEIGHT, IK_EE_GAIN = 1.0, 0.1, 5.0
IK_BASE_WEIGHT, IK_BASE_GAIN = np.array([1, 1, 0.05, 0.5, 0.05, 1.0]), 10.0
IK_POSTURE_WEIGHT, IK_POSTURE_GAIN = 1e-3, 5.0
IK_DAMPING = 1e-6
#: EE waypoints, offsets in [m] from the stand pose's EE position (world axes).
IK_WAYPOINTS = ((0.10, 0.0, 0.05), (0.05, 0.15, -0.05), (0.10, -0.15, 0.10), (0.15, 0.0, -0.10))


@dataclass(frozen=True)
class BenchConfig:
    """Options of the whole-body controller benchmark."""

    walk_ticks: int = 2500
    """Timed controller ticks while walking (>= 2000)."""
    walk_warmup: int = 500
    """Untimed ticks before the walking timing (the command starts at 0.5 s)."""
    stand_ticks: int = 2000
    """Timed controller ticks while standing (>= 2000)."""
    stand_warmup: int = 250
    """Untimed ticks before the standing timing."""
    replay_ticks: int = 1000
    """Recorded walking ID QPs re-solved by each solver (part 4)."""
    ik_dt: float = 0.01
    """Differential-IK step in [s]."""
    ik_segment_ticks: int = 250
    """IK ticks per EE waypoint: the target moves for the first half, then holds."""
    idle_wait: float = 0.0
    """Wait up to this many seconds for other processes to leave the CPUs (< 10 % load)."""
    out_dir: Path = Path(__file__).resolve().parent / "results"
    """Where wbc.json and wbc.md go."""
    baseline: str | None = None
    """A commit (hash, tag, branch) whose walking tick to time in the same run, e.g. the
    code before a speed-up; its ``benchmarks/bench_wbc.py`` must have ``id_tick``."""
    arm_baseline: str | None = None
    """A commit whose fixed-base arm ticks (part 5, DAQP) to time in the same run; its
    ``benchmarks/bench_wbc.py`` must have ``arm_tick``."""


# --------------------------------------------------------------------------- helpers
def stats(ns: list[int] | np.ndarray) -> dict:
    """Median, p99, mean, max and count of durations given in [ns], reported in [us]."""
    us = np.asarray(ns, dtype=float) / 1e3
    return {
        "median_us": float(np.median(us)),
        "p99_us": float(np.percentile(us, 99)),
        "mean_us": float(np.mean(us)),
        "max_us": float(np.max(us)),
        "n": int(us.size),
    }


def wrap_timer(obj: object, name: str, log: list[int]) -> None:
    """Replace ``obj.name`` by an instance attribute appending each call's duration [ns]."""
    fn = getattr(obj, name)

    def timed(*args, **kwargs):
        t0 = time.perf_counter_ns()
        out = fn(*args, **kwargs)
        log.append(time.perf_counter_ns() - t0)
        return out

    setattr(obj, name, timed)


def copy_problem(p: QPProblem) -> QPProblem:
    """Deep copy (a builder may reuse its buffers between ticks)."""
    arrays = {
        f.name: np.array(getattr(p, f.name)) for f in dataclasses.fields(p) if f.name != "key"
    }
    return QPProblem(**arrays, key=p.key)


def _scene() -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = b1z1.build_scene("plane", 0.0, None, seed=0).model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    mujoco.mj_forward(model, data)
    return model, data


# --------------------------------------------------------------------------- 1. ID tick
#: the walking command is sent every this many ticks (50 Hz at 500 Hz: a high level's
#: rate; this project's sends at 10 Hz), the controller holding it in between
COMMAND_TICKS = 10


def _walk_command(wbc: B1Z1WholeBodyController, t: float) -> None:
    """From 0.5 s on v_x 0.4 m/s and yaw 0.5 rad/s, sent every ``COMMAND_TICKS`` ticks."""
    if round(t / wbc.controller.cfg.dt) % COMMAND_TICKS:
        return
    moving = t > 0.5
    wbc.controller.set_command(v_x=0.4 if moving else 0.0, yaw_rate=0.5 if moving else 0.0)


def _stand_command(wbc: B1Z1WholeBodyController, t: float) -> None:
    if t == 0.0:
        wbc.controller.set_command(ee_target=pin.SE3(np.eye(3), np.array([0.6, 0.0, 0.7])))


def id_tick(
    command: Callable[[B1Z1WholeBodyController, float], None],
    warmup: int,
    ticks: int,
    record: int = 0,
    options: dict | None = None,
    parts: bool = True,
) -> dict:
    """Run the ID controller in MuJoCo; time its parts (or record ``record`` QPs instead).

    ``options`` override the controller's configuration (e.g. ``solver``). The closed
    loop's real-time factor is simulated time over the wall time of the timed ticks,
    ``mj_step`` and the bridge included. ``parts=False`` times only the whole tick
    (``compute`` and the step around it) in a loop that does nothing else
    (:func:`_closed_loop`): no timer runs inside ``compute``, whose own cost each inner
    timer (~1 us in the loop) would add to; the parts' entries are then absent.
    """
    model, data = _scene()
    wbc = B1Z1WholeBodyController(model, **(options or {}))
    ctl = wbc.controller
    if not parts and not record:
        return _closed_loop(wbc, model, data, command, warmup, ticks)
    logs: dict[str, list[int]] = {k: [] for k in ("update", "build", "solve", "compute", "step")}
    problems: list[QPProblem] = []
    iters, stances, statuses = [], [], []
    wall0 = 0.0
    relaxed = 0
    # per tick: build + solve, either the separate calls or the controller's one-kernel
    # lane (LeggedLane.run: build, solve and torques), and the ticks in the lane
    tick_bs, lane_ns, lane_ticks, tick_iters = [], [0], [0], [0]
    run, run_walking = LeggedLane.run, getattr(LeggedLane, "run_walking", None)

    def lane_run(self, ctl, _run=run):
        t0 = time.perf_counter_ns()
        try:
            out = _run(self, ctl)
        finally:
            lane_ns[0] += time.perf_counter_ns() - t0
            lane_ticks[0] += 1
        if out is not None:
            tick_iters[0] = out[0].iterations
        return out

    def lane_run_walking(self, ctl, *args, _run=run_walking):
        # the locomotion kernel and the lane as one call: counted whole as build + solve
        # (the locomotion kernel's time in it); a call whose stance changed ran only
        # the frame batches and the locomotion kernel, and counts in neither
        t0 = time.perf_counter_ns()
        flags, out = _run(self, ctl, *args)
        if out is not None:
            lane_ns[0] += time.perf_counter_ns() - t0
            lane_ticks[0] += 1
            tick_iters[0] = out[0].iterations
        return flags, out

    for i in range(warmup + ticks):
        if i == warmup:
            wall0 = time.perf_counter()
        timing = i >= warmup and not record
        if i == warmup:
            if record:
                build = ctl.qp.build

                def recording(*args, _build=build, **kwargs):
                    p = _build(*args, **kwargs)
                    problems.append(copy_problem(p))
                    return p

                ctl.qp.build = recording
            else:
                # (compute calls _update, which may leave the frame batches to the lane)
                update = "_update" if hasattr(ctl.robot, "_update") else "update"
                wrap_timer(ctl.robot, update, logs["update"])
                wrap_timer(ctl.qp, "build", logs["build"])
                wrap_timer(ctl.solver, "solve", logs["solve"])
                wrap_timer(ctl, "compute", logs["compute"])
                LeggedLane.run = lane_run
                if run_walking is not None:
                    LeggedLane.run_walking = lane_run_walking
                solve = ctl.solver.solve

                def counting(p, _solve=solve):
                    sol = _solve(p)
                    tick_iters[0] = sol.iterations
                    return sol

                ctl.solver.solve = counting
        command(wbc, i * model.opt.timestep)
        n_b, n_s, lane_ns[0] = len(logs["build"]), len(logs["solve"]), 0
        t0 = time.perf_counter_ns()
        out = wbc.step(data)
        dt_step = time.perf_counter_ns() - t0
        if timing:
            tick_bs.append(sum(logs["build"][n_b:]) + sum(logs["solve"][n_s:]) + lane_ns[0])
            iters.append(tick_iters[0])
            logs["step"].append(dt_step)
            relaxed += out.relaxed > 0
            stances.append(len(out.stance))
            statuses.append(out.status)
        mujoco.mj_step(model, data)
        if data.qpos[2] < 0.3:
            raise RuntimeError(f"the robot fell at tick {i} (z={data.qpos[2]:.3f})")
        if record and len(problems) >= record:
            break
    wall = time.perf_counter() - wall0
    LeggedLane.run = run
    if run_walking is not None:
        LeggedLane.run_walking = run_walking
    if record:
        return {"problems": problems, "eps_abs": ctl.solver.eps_abs}
    if len(logs["update"]) == ticks:  # one update per tick
        ubs = stats(np.add(logs["update"], tick_bs))
        rest = np.array(logs["compute"], dtype=float) - logs["update"] - tick_bs
    else:  # pragma: no cover - a controller that updates more or less often
        ubs = {
            "median_us": stats(logs["update"])["median_us"] + stats(tick_bs)["median_us"],
            "p99_us": float("nan"),
            "note": "sum of per-call medians",
        }
        rest = np.array(logs["compute"], dtype=float)
    n_stance = np.bincount(stances, minlength=5)
    empty = {"median_us": float("nan"), "p99_us": float("nan"), "mean_us": float("nan")}
    return {
        "solver": ctl.cfg.solver,
        "realtime_factor": ticks * model.opt.timestep / wall,
        "rest_of_compute": stats(rest),
        "ticks": ticks,
        "update": stats(logs["update"]),
        "build": stats(logs["build"]) if logs["build"] else empty,
        "solve": stats(logs["solve"]) if logs["solve"] else empty,
        "build_solve": stats(tick_bs),
        "lane_ticks": int(lane_ticks[0]),
        "update_build_solve": ubs,
        "compute": stats(logs["compute"]),
        "step": stats(logs["step"]),
        "solver_iterations_median": float(np.median(iters)),
        "ticks_by_contacts": {str(k): int(n) for k, n in enumerate(n_stance) if n},
        "not_ok": int(sum(s != "ok" for s in statuses)),
        "cold_retries": int(ctl.solver.cold_retries),
        "relaxed_ticks": int(relaxed),
        "final_base_xy": [float(x) for x in data.qpos[:2]],
    }


def _closed_loop(
    wbc: B1Z1WholeBodyController,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    command: Callable[[B1Z1WholeBodyController, float], None],
    warmup: int,
    ticks: int,
) -> dict:
    """:func:`id_tick` with ``parts=False``: command, step and ``mj_step``, timed whole.

    Only ``compute`` (one timer) and the step around it are timed; the real-time factor
    is the timed ticks' simulated time over their wall time. The base height is checked
    every 50 ticks and at the end (a fall takes far longer than 0.1 s).
    """
    ctl = wbc.controller
    computes: list[int] = []
    steps: list[int] = []
    not_ok = 0
    dt = model.opt.timestep
    clock = time.perf_counter_ns
    for i in range(warmup):
        command(wbc, i * dt)
        wbc.step(data)
        mujoco.mj_step(model, data)
    wrap_timer(ctl, "compute", computes)
    wall0 = time.perf_counter()
    for i in range(warmup, warmup + ticks):
        command(wbc, i * dt)
        t0 = clock()
        out = wbc.step(data)
        steps.append(clock() - t0)
        not_ok += out.status != "ok"
        mujoco.mj_step(model, data)
        if not i % 50 and data.qpos[2] < 0.3:
            raise RuntimeError(f"the robot fell at tick {i} (z={data.qpos[2]:.3f})")
    wall = time.perf_counter() - wall0
    if data.qpos[2] < 0.3:
        raise RuntimeError(f"the robot fell (z={data.qpos[2]:.3f})")
    return {
        "realtime_factor": ticks * dt / wall,
        "compute": stats(computes),
        "step": stats(steps),
        "not_ok": int(not_ok),
    }


#: Parts of a walking tick, in compute's order: (label, what is timed).
BREAKDOWN_PARTS = (
    (
        "Pinocchio update",
        "RobotModel._update: computeAllTerms, frame placements, the joint Jacobians' "
        "rates (the frame batches' kernel: here, or first thing in the one-kernel tick)",
    ),
    (
        "locomotion reference and EE target",
        "LeggedManipulatorController._walk_tick: one compiled kernel (gait switch and "
        "schedule, base reference, command frame, footholds, swing curves, the EE target's "
        "projection, rate limit and integral) and the Python around it (the base reference's "
        "and command frame's state in and out, the base, foot and EE tasks' targets and "
        "weights, the contacts' force scales); on a one-kernel tick the Python before "
        "the kernel (_walk_inputs) and, when the stance changed, after it (_walk_outputs)",
    ),
    ("support polygon", "SupportPolygon.set_stance"),
    (
        "QP build",
        "InverseDynamicsQP.build: the parameters it gathers and its fused kernel (task "
        "references, H and g, contact, dynamics and torque rows, BaseBounds and "
        "SupportPolygon rows, the joint-limit box), the workspace lookup",
    ),
    ("solve", "the solver, its checks included"),
    (
        "QP build, solve and torques in one kernel",
        "LeggedLane.run: a tick whose QP has the structure of an earlier one in its stance; "
        "the per-tick values the build reads (contact gains and force scales, the bounds' "
        "limits, the support feet, the CoM drift) and one kernel (parameters, the fused "
        "build, DAQP, torques); the other ticks take the three rows around it",
    ),
    (
        "locomotion kernel, QP build, solve and torques in one kernel",
        "LeggedLane.run_walking: a tick whose stance did not change; the lane's per-tick "
        "values and one kernel (the frame batches, the locomotion kernel, the hand-off of "
        "the force scales and swing targets, then LeggedLane.run's kernel)",
    ),
    ("torques", "recovery from the QP answer, damping, arm friction feed-forward, clip"),
    ("compute's own glue", "compute's remaining lines"),
    ("bridge", "MuJoCo state to Pinocchio's and torques to ctrl (step less compute)"),
)


def breakdown_tick(warmup: int, ticks: int) -> dict:
    """Time a walking tick's parts (:data:`BREAKDOWN_PARTS`) with per-call timers.

    A separate run from :func:`id_tick`: each timed call adds ~0.3 us of timer, so the
    parts' sum exceeds the untimed tick. A call made inside another timed call counts
    in the outer one's part.
    Returns per-part mean and median [us] per tick and calls per tick.
    """
    from wbc_qp.controllers import legged_manipulator as lm

    model, data = _scene()
    wbc = B1Z1WholeBodyController(model)
    ctl = wbc.controller
    names = [p[0] for p in BREAKDOWN_PARTS]
    acc = dict.fromkeys(names, 0)
    calls = dict.fromkeys(names, 0)
    depth = [0]
    restore: list[tuple[object, str, object, bool]] = []

    def timed(obj: object, attr: str, part: str, nested: bool = False) -> None:
        fn = getattr(obj, attr)
        own = attr in vars(obj) if not isinstance(obj, type) else False

        def wrapper(*args, **kwargs):
            if depth[0] and not nested:
                return fn(*args, **kwargs)
            depth[0] += not nested
            t0 = time.perf_counter_ns()
            try:
                return fn(*args, **kwargs)
            finally:
                acc[part] += time.perf_counter_ns() - t0
                calls[part] += 1
                depth[0] -= not nested

        if isinstance(obj, type):
            restore.append((obj, attr, vars(obj)[attr], True))
            setattr(obj, attr, lambda self, *a, _w=wrapper, **k: _w(self, *a, **k))
        else:
            restore.append((obj, attr, fn, own))
            setattr(obj, attr, wrapper)

    qp = ctl.qp
    timed(ctl.robot, "_update", "Pinocchio update")
    timed(ctl, "_walk_tick", "locomotion reference and EE target")
    timed(ctl, "_walk_inputs", "locomotion reference and EE target")
    timed(ctl, "_walk_outputs", "locomotion reference and EE target")
    timed(ctl.support, "set_stance", "support polygon")
    timed(qp, "build", "QP build")
    timed(ctl.solver, "solve", "solve")
    timed(LeggedLane, "run", "QP build, solve and torques in one kernel")
    timed(LeggedLane, "run_walking", "locomotion kernel, QP build, solve and torques in one kernel")
    timed(qp, "torques", "torques")
    timed(ctl, "_arm_friction_feedforward", "torques")
    timed(lm._kernels, "finish_torques", "torques")
    timed(lm._kernels, "legged_torques", "torques")
    timed(ctl, "compute", "compute's own glue", nested=True)
    per_tick: dict[str, list[int]] = {k: [] for k in names}
    counts = dict.fromkeys(names, 0)
    try:
        for i in range(warmup + ticks):
            for k in names:
                acc[k] = calls[k] = 0
            _walk_command(wbc, i * model.opt.timestep)
            t0 = time.perf_counter_ns()
            wbc.step(data)
            step = time.perf_counter_ns() - t0
            mujoco.mj_step(model, data)
            if i < warmup:
                continue
            compute = acc["compute's own glue"]
            acc["bridge"], calls["bridge"] = step - compute, 1
            inner = sum(acc[k] for k in names if k not in ("compute's own glue", "bridge"))
            acc["compute's own glue"] = compute - inner
            for k in names:
                per_tick[k].append(acc[k])
                counts[k] += calls[k]
    finally:
        for obj, attr, fn, own in reversed(restore):
            if own:
                setattr(obj, attr, fn)
            else:
                delattr(obj, attr)
    rows = {}
    for label, what in BREAKDOWN_PARTS:
        s = stats(per_tick[label])
        rows[label] = {
            "what": what,
            "mean_us": s["mean_us"],
            "median_us": s["median_us"],
            "calls_per_tick": counts[label] / ticks,
        }
    total = np.sum([per_tick[k] for k in names], axis=0)
    return {"ticks": ticks, "parts": rows, "step_with_timers": stats(total)}


def walk_lane_side_by_side(warmup: int, ticks: int) -> dict:
    """Time the one-call walking tick against the two calls it replaces, ticks interleaved.

    Two controllers in two scenes walk the same command in this one process, one with
    ``LeggedLane.run_walking`` (the locomotion kernel and the stance's lane as one call)
    and one with the two calls (``_walk_lane`` off); each tick both step, the order
    alternating, so both see the same machine: a ratio that the machine's changes of pace
    (which move whole runs by up to ~1.5x here) leave alone. Times the step (bridge +
    ``compute``) [us].
    """
    rows: dict[bool, dict] = {}
    for fuse in (True, False):
        model, data = _scene()
        wbc = B1Z1WholeBodyController(model)
        wbc.controller._walk_lane = fuse
        rows[fuse] = {"model": model, "data": data, "wbc": wbc, "ns": [], "one_call": 0}
    by_ctl = {id(r["wbc"].controller): r for r in rows.values()}
    run_walking = LeggedLane.run_walking

    def counted(self, ctl, *args, _run=run_walking):  # (the calls that ran the lane)
        flags, out = _run(self, ctl, *args)
        by_ctl[id(ctl)]["one_call"] += out is not None
        return flags, out

    LeggedLane.run_walking = counted
    try:
        for i in range(warmup + ticks):
            if i == warmup:
                for r in rows.values():
                    r["one_call"] = 0
            for fuse in (True, False) if i % 2 else (False, True):
                r = rows[fuse]
                _walk_command(r["wbc"], i * r["model"].opt.timestep)
                t0 = time.perf_counter_ns()
                r["wbc"].step(r["data"])
                dt = time.perf_counter_ns() - t0
                mujoco.mj_step(r["model"], r["data"])
                if r["data"].qpos[2] < 0.3:
                    raise RuntimeError(f"the robot fell at tick {i} (one call: {fuse})")
                if i >= warmup:
                    r["ns"].append(dt)
    finally:
        LeggedLane.run_walking = run_walking
    one, two = stats(rows[True]["ns"]), stats(rows[False]["ns"])
    return {
        "ticks": ticks,
        "one_call_step": one,
        "two_calls_step": two,
        "ratio": two["median_us"] / one["median_us"],
        "one_call_ticks": rows[True]["one_call"],
        "one_call_ticks_of_the_two_call_controller": rows[False]["one_call"],
    }


_BASELINE_SCRIPT = """
import json, sys
sys.path.insert(0, "benchmarks")
import bench_wbc as b
r = b.id_tick(b._walk_command, {warmup}, {ticks})
keys = ("update", "build", "solve", "update_build_solve", "compute", "step")
print("BASELINE " + json.dumps({{k: r[k]["median_us"] for k in keys if k in r}}))
"""


def _alternate(rev: str, script: str, what: str, repeats: int) -> tuple[str, dict]:
    """Run ``script`` in commit ``rev``'s tree and in this checkout's, taking turns.

    ``repeats`` times per tree; each run prints one ``BASELINE <json>`` line of figures.
    Returns the commit and, per tree (``"baseline"``, ``"ours"``), each figure's lowest.
    """
    commit = resolve(rev, "baseline")
    runs: dict[str, list[dict]] = {"baseline": [], "ours": []}
    root = Path(__file__).resolve().parents[1]
    with checkouts({"baseline": commit}, "bench_wbc_") as trees:
        for _ in range(repeats):
            for who, tree in (("ours", root), ("baseline", trees["baseline"])):
                done = subprocess.run(
                    [sys.executable, "-c", script],
                    cwd=tree,
                    env={**os.environ, "PYTHONPATH": str(tree)},
                    capture_output=True,
                    text=True,
                    check=False,
                )
                lines = [x for x in done.stdout.splitlines() if x.startswith("BASELINE ")]
                if done.returncode or not lines:
                    raise RuntimeError(f"{who} {what} failed: {done.stderr[-2000:]}")
                runs[who].append(json.loads(lines[-1].split(" ", 1)[1]))
    return commit, {who: {k: min(r[k] for r in rs) for k in rs[0]} for who, rs in runs.items()}


def baseline_tick(rev: str, warmup: int, ticks: int, repeats: int = 3) -> dict:
    """Time commit ``rev``'s walking tick and this checkout's, alternately, in subprocesses.

    The same script (each tree's own ``id_tick``, at its defaults) runs ``repeats`` times
    per tree, the two trees taking turns, so both see the same machine load. Returns
    per tree the medians [us] of the parts, each the lowest of its runs.
    """
    script = _BASELINE_SCRIPT.format(warmup=warmup, ticks=ticks)
    return _baseline_result(rev, *_alternate(rev, script, "walking tick", repeats), repeats)


def _baseline_result(rev: str, commit: str, best: dict, repeats: int) -> dict:
    return {
        "rev": rev,
        "commit": commit,
        "repeats": repeats,
        "median_us": best["baseline"],
        "ours_median_us": best["ours"],
    }


_ARMS_SCRIPT = """
import json, sys
sys.path.insert(0, "benchmarks")
import bench_wbc as b
r = {{n: b.arm_tick(n, "daqp", {ticks}, {warmup})["compute"]["median_us"] for n in {arms!r}}}
print("BASELINE " + json.dumps(r))
"""


def baseline_arms(rev: str, ticks: int = 2500, warmup: int = 500, repeats: int = 3) -> dict:
    """:func:`baseline_tick` for part 5: every arm's ``compute`` (DAQP), both trees.

    Commit ``rev``'s ``benchmarks/bench_wbc.py`` must have ``arm_tick``.
    """
    script = _ARMS_SCRIPT.format(ticks=ticks, warmup=warmup, arms=ARMS)
    return _baseline_result(rev, *_alternate(rev, script, "arm ticks", repeats), repeats)


# --------------------------------------------------------------------------- 4. solvers
def solver_replay(problems: list[QPProblem], eps_abs: float) -> dict:
    """Re-solve recorded ID QPs: persistent ProxQPSolver vs one-shot proxsuite vs daqp.

    Every solution is compared with a reference: DAQP (an exact active-set solver) when
    qpsolvers has it, else a cold ProxQP solve at ``eps_abs = 1e-9``.
    """
    big = 1e20
    clipped = [
        [np.clip(a, -big, big) for a in (p.H, p.g, p.A, p.b, p.C, p.l, p.u, p.lb, p.ub)]
        for p in problems
    ]

    def proxqp_once(args: list[np.ndarray], eps: float) -> tuple[np.ndarray | None, bool]:
        H, g, A, b, C, lo, hi, lb, ub = args
        res = proxsuite.proxqp.dense.solve(
            H, g, A, b, C, lo, hi, l_box=lb, u_box=ub, eps_abs=eps, eps_rel=0.0, max_iter=1000
        )
        return res.x, res.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED

    persistent = ProxQPSolver(eps_abs=eps_abs)

    def proxqp_persistent(i: int) -> tuple[np.ndarray | None, bool]:
        sol = persistent.solve(problems[i])
        return sol.x, sol.ok

    direct = DaqpSolver()
    daqp_split: list[tuple[float, float, int]] = []  # DAQP's own set-up / solve [s], iters

    def daqp_direct(i: int) -> tuple[np.ndarray | None, bool]:
        sol = direct.solve(problems[i])
        return sol.x, sol.ok

    whole = DaqpSolver(eliminate_equalities=False)

    def daqp_whole(i: int) -> tuple[np.ndarray | None, bool]:
        sol = whole.solve(problems[i])
        return sol.x, sol.ok

    cases: dict[str, Callable[[int], tuple[np.ndarray | None, bool]]] = {
        "ProxQPSolver (persistent, warm-started)": proxqp_persistent,
        "DaqpSolver (direct, cold, checked)": daqp_direct,
        "DaqpSolver, equality rows not eliminated": daqp_whole,
        "proxsuite.proxqp.dense.solve (one-shot)": lambda i: proxqp_once(clipped[i], eps_abs),
    }
    reference = "proxsuite.proxqp.dense.solve at eps_abs 1e-9"
    if "daqp" in qpsolvers.available_solvers:
        converted = []
        for p in problems:
            up, lo = np.isfinite(p.u), np.isfinite(p.l)
            G = np.vstack([p.C[up], -p.C[lo]])
            h = np.concatenate([p.u[up], -p.l[lo]])
            lb, ub = np.clip(p.lb, -big, big), np.clip(p.ub, -big, big)
            converted.append((p.H, p.g, G, h, p.A, p.b, lb, ub))

        def daqp(i: int) -> tuple[np.ndarray | None, bool]:
            x = qpsolvers.solve_qp(*converted[i], solver="daqp")
            return x, x is not None

        cases["qpsolvers.solve_qp(solver='daqp') (one-shot)"] = daqp
        reference = "qpsolvers + daqp"
    rows: dict[str, dict] = {}
    solutions: dict[str, list] = {name: [] for name in cases}
    times: dict[str, list[int]] = {name: [] for name in cases}
    for i in range(len(problems)):  # the solvers taking turns on each QP (same machine load)
        for name, solve in cases.items():
            t0 = time.perf_counter_ns()
            x, ok = solve(i)
            times[name].append(time.perf_counter_ns() - t0)
            solutions[name].append(x if ok else None)
    for name, xs in solutions.items():
        rows[name] = {**stats(times[name]), "failed": sum(x is None for x in xs)}
    if reference == "qpsolvers + daqp":
        ref = solutions["qpsolvers.solve_qp(solver='daqp') (one-shot)"]
    else:
        ref = [proxqp_once(args, 1e-9)[0] for args in clipped]
    for name, xs in solutions.items():
        pairs = [(p, x, r) for p, x, r in zip(problems, xs, ref, strict=True) if x is not None]
        dx = [float(np.abs(x - r).max()) for _, x, r in pairs if r is not None]
        gap = [p.objective(x) - p.objective(r) for p, x, r in pairs if r is not None]
        rows[name].update(
            median_dx=float(np.median(dx)) if dx else float("nan"),
            max_dx=float(np.max(dx)) if dx else float("nan"),
            qps_dx_over_1e_3=int(np.sum(np.array(dx) > 1e-3)),
            max_objective_excess=float(np.max(gap)) if gap else float("nan"),
            max_violation=float(max((p.violation(x) for p, x, _ in pairs), default=np.nan)),
        )
    sizes = sorted({(p.n, p.A.shape[0], p.C.shape[0]) for p in problems})
    # DAQP's own clock, which only its Python wrapper reports (DaqpSolver calls DAQP's C
    # function directly when the kernels run): the same QPs once more through the wrapper
    with _compiled.reference_path():
        for p in problems:
            sol = direct.solve(p)
            info = direct.last_info
            daqp_split.append((info["setup_time"], info["solve_time"], sol.iterations))
    split = np.array(daqp_split, dtype=float).reshape(-1, 3)
    return {
        "problems": len(problems),
        "sizes_n_neq_nin": sizes,
        "reference": reference,
        "rows": rows,
        # where DaqpSolver's time goes, by DAQP's own clock (the rest: Python, the stacking
        # and the answer's check)
        "daqp_split": {
            "setup_median_us": float(np.median(split[:, 0]) * 1e6) if len(split) else None,
            "solve_mean_us": float(np.mean(split[:, 1]) * 1e6) if len(split) else None,
            "iterations_mean": float(np.mean(split[:, 2])) if len(split) else None,
        },
    }


# --------------------------------------------------------------------------- 2./3. IK
def ik_targets(p0: np.ndarray, rotation: np.ndarray, segment: int) -> list[pin.SE3]:
    """EE targets per tick: move linearly to each waypoint over half a segment, then hold."""
    out, start = [], p0.copy()
    for offset in IK_WAYPOINTS:
        goal = p0 + np.array(offset)
        for k in range(segment):
            s = min(1.0, k / (segment // 2))
            out.append(pin.SE3(rotation, start + s * (goal - start)))
        start = goal
    return out


def limit_violation(model: pin.Model, q: np.ndarray) -> float:
    """Largest excess of ``q`` over the joint position limits in [rad] (0 inside)."""
    lo, hi = model.lowerPositionLimit[7:], model.upperPositionLimit[7:]
    return float(max(0.0, np.max(lo - q[7:]), np.max(q[7:] - hi)))


def _ik_result(
    name: str, times: dict, ee: list, feet_drift: float, targets: list, violation: float
) -> dict:
    seg = len(targets) // len(IK_WAYPOINTS)
    ends = [seg * (i + 1) - 1 for i in range(len(IK_WAYPOINTS))]
    err = [float(np.linalg.norm(ee[i] - targets[i].translation)) for i in ends]
    return {
        "name": name,
        **{k: stats(v) for k, v in times.items()},
        "ee_error_end_of_segments_m": err,
        "final_ee_error_m": err[-1],
        "max_foot_drift_m": feet_drift,
        "max_joint_limit_violation_rad": violation,
        "ee_path": np.array(ee),
    }


def ours_ik(targets: list[pin.SE3], dt: float, backend: str) -> dict:
    """Our DifferentialIKQP over ``targets``.

    ``backend``: ``"daqp"`` (:class:`DaqpSolver`, the default), ``"proxqp"``
    (:class:`ProxQPSolver`, warm-started) or ``"qpsolvers:<name>"``.
    """
    robot = RobotModel(b1z1.load_pinocchio())
    q = b1z1.stand_configuration(robot.model)
    zero = np.zeros(robot.nv)
    robot.update(q, zero)
    ee = FrameTask(robot, EE_FRAME, IK_EE_WEIGHT, IK_EE_ROT_WEIGHT, ik_gain=IK_EE_GAIN)
    base = BaseTask(robot, BASE_FRAME, IK_BASE_WEIGHT, ik_gain=IK_BASE_GAIN)
    base.set_target(robot.frame_placement(base.frame_id))
    posture = PostureTask(robot, IK_POSTURE_WEIGHT, ik_gain=IK_POSTURE_GAIN)
    posture.set_target(q)
    contacts = [PointContact(robot, f) for f in b1z1.FOOT_FRAMES]
    feet0 = [robot.frame_placement(c.frame_id).translation.copy() for c in contacts]
    ik = DifferentialIKQP(robot, [ee, base, posture], contacts, dt=dt, damping=IK_DAMPING)
    if backend == "daqp":
        solver = DaqpSolver()
    elif backend == "proxqp":
        solver = ProxQPSolver(eps_abs=1e-9)
    else:
        solver = QpsolversSolver(backend.removeprefix("qpsolvers:"))
    times = {k: [] for k in ("update", "build", "solve", "total")}
    path, drift, violation = [], 0.0, 0.0
    for target in targets:
        ee.set_target(target)
        t0 = time.perf_counter_ns()
        robot.update_kinematics(q, zero)
        t1 = time.perf_counter_ns()
        p = ik.build(copy=False)
        t2 = time.perf_counter_ns()
        sol = solver.solve(p)
        t3 = time.perf_counter_ns()
        if not sol.ok:
            raise RuntimeError(f"our differential IK ({backend}) failed: {sol.status}")
        for k, a, b in (
            ("update", t0, t1),
            ("build", t1, t2),
            ("solve", t2, t3),
            ("total", t0, t3),
        ):
            times[k].append(b - a)
        q = pin.integrate(robot.model, q, sol.x * dt)
        violation = max(violation, limit_violation(robot.model, q))
        pin.framesForwardKinematics(robot.model, robot.data, q)
        path.append(robot.data.oMf[ee.frame_id].translation.copy())
        drift = max(
            drift,
            *(
                np.linalg.norm(robot.data.oMf[c.frame_id].translation - f0)
                for c, f0 in zip(contacts, feet0, strict=True)
            ),
        )
    solver_name = {"daqp": "DaqpSolver", "proxqp": "ProxQPSolver (warm)"}.get(
        backend, f"QpsolversSolver({backend.removeprefix('qpsolvers:')})"
    )
    name = f"ours: DifferentialIKQP + {solver_name}"
    return _ik_result(name, times, path, drift, targets, violation)


def _pink_foot_task(frame: str):
    """Return a pink FrameTask restricted to its 3 position rows (a point contact), gain 0."""

    class FootPosition(pink.tasks.FrameTask):
        def compute_error(self, configuration):
            return super().compute_error(configuration)[:3]

        def compute_jacobian(self, configuration):
            return super().compute_jacobian(configuration)[:3]

    return FootPosition(frame, position_cost=1.0, orientation_cost=0.0, gain=0.0)


def unique_frame_names(model: pin.Model) -> pin.Model:
    """Rename non-BODY frames that share a BODY frame's name (pink looks frames up by name).

    The B1 + Z1 model has a FIXED_JOINT and a BODY frame both named ``gripperStator`` (same
    placement); ``model.getFrameId(name)`` without a type raises on such a name.
    """
    bodies = {f.name for f in model.frames if f.type == pin.FrameType.BODY}
    for i, frame in enumerate(model.frames):
        if frame.type != pin.FrameType.BODY and frame.name in bodies:
            frame.name = f"{frame.name}_{str(frame.type).split('.')[-1].lower()}"
            model.frames[i] = frame
    return model


def pink_ik(targets: list[pin.SE3], dt: float, solver: str) -> dict:
    """Run pink's differential IK with the equivalent tasks (weights -> costs, gains -> alpha).

    Our objective ``w |J v - k e|^2`` is pink's ``c^2 |J dq + alpha e|^2`` with
    ``c = sqrt(w)``, ``alpha = k dt`` and ``dq = v dt``; the Tikhonov damping maps 1:1.
    The feet are pink *constraints* (hard equalities ``J_foot dq = 0``, position rows).
    """
    model = unique_frame_names(b1z1.load_pinocchio())
    q = b1z1.stand_configuration(model)
    config = pink.Configuration(model, model.createData(), q)
    w = np.sqrt(IK_BASE_WEIGHT)
    ee = pink.tasks.FrameTask(
        EE_FRAME, np.sqrt(IK_EE_WEIGHT), np.sqrt(IK_EE_ROT_WEIGHT), gain=IK_EE_GAIN * dt
    )
    base = pink.tasks.FrameTask(BASE_FRAME, w[:3], w[3:], gain=IK_BASE_GAIN * dt)
    base.set_target_from_configuration(config)
    posture = pink.tasks.PostureTask(np.sqrt(IK_POSTURE_WEIGHT), gain=IK_POSTURE_GAIN * dt)
    posture.set_target(q)
    feet = [_pink_foot_task(f) for f in b1z1.FOOT_FRAMES]
    for f in feet:
        f.set_target_from_configuration(config)
    feet0 = [config.get_transform_frame_to_world(f).translation.copy() for f in b1z1.FOOT_FRAMES]
    ee_id = model.getFrameId(EE_FRAME)
    times = {k: [] for k in ("update", "solve_ik", "total")}
    path, drift, violation = [], 0.0, 0.0
    for target in targets:
        ee.set_target(target)
        t0 = time.perf_counter_ns()
        config.update(q)
        t1 = time.perf_counter_ns()
        v = pink.solve_ik(
            config,
            [ee, base, posture],
            dt,
            solver=solver,
            damping=IK_DAMPING,
            constraints=feet,
            safety_break=False,  # joint3 sits on its limit: solver tolerance overshoots 1e-6
        )
        t2 = time.perf_counter_ns()
        for k, a, b in (("update", t0, t1), ("solve_ik", t1, t2), ("total", t0, t2)):
            times[k].append(b - a)
        q = pin.integrate(model, q, v * dt)
        violation = max(violation, limit_violation(model, q))
        pin.framesForwardKinematics(model, config.data, q)
        path.append(config.data.oMf[ee_id].translation.copy())
        drift = max(
            drift,
            *(
                np.linalg.norm(config.get_transform_frame_to_world(f).translation - f0)
                for f, f0 in zip(b1z1.FOOT_FRAMES, feet0, strict=True)
            ),
        )
    name = f"pink.solve_ik(solver='{solver}')"
    return _ik_result(name, times, path, drift, targets, violation)


def ik_benchmark(cfg: BenchConfig) -> dict:
    """Parts 2 and 3: our differential IK and pink over the same EE targets."""
    model = b1z1.load_pinocchio()
    data = model.createData()
    pin.framesForwardKinematics(model, data, b1z1.stand_configuration(model))
    ee0 = data.oMf[model.getFrameId(EE_FRAME, pin.FrameType.BODY)]
    targets = ik_targets(ee0.translation.copy(), ee0.rotation.copy(), cfg.ik_segment_ticks)
    runs = [ours_ik(targets, cfg.ik_dt, "daqp"), ours_ik(targets, cfg.ik_dt, "proxqp")]
    if "daqp" in qpsolvers.available_solvers:
        runs.append(ours_ik(targets, cfg.ik_dt, "qpsolvers:daqp"))
    notes = []
    if pink is None:
        notes.append(f"pink rows skipped: {PINK_ERROR}")
    else:
        for solver in ("daqp", "proxqp"):
            if solver not in qpsolvers.available_solvers:
                notes.append(f"pink + {solver} skipped: qpsolvers has no {solver!r} backend")
                continue
            logging.disable(logging.WARNING)  # pink warns on every out-of-limit tick
            try:
                runs.append(pink_ik(targets, cfg.ik_dt, solver))
            finally:
                logging.disable(logging.NOTSET)
    ref_path = runs[0]["ee_path"]
    for run in runs:
        path = run.pop("ee_path")
        run["max_ee_path_gap_to_ours_m"] = float(np.linalg.norm(path - ref_path, axis=1).max())
    pink_daqp = [r for r in runs if r["name"] == "pink.solve_ik(solver='daqp')"]
    ratio = (
        runs[0]["total"]["median_us"] / pink_daqp[0]["total"]["median_us"] if pink_daqp else None
    )
    return {
        "ticks": len(targets),
        "dt": cfg.ik_dt,
        "runs": runs,
        "notes": notes,
        "pink_ratio": ratio,
        "target_pink_ratio": TARGET_PINK_RATIO,
    }


# --------------------------------------------------------------------------- 5. arms
def _arm_circle(t: float, center: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """EE target on a 5 cm Lissajous curve (0.25 Hz) around ``center``: p, dp, ddp."""
    w, a = 2 * np.pi * 0.25, np.array([0.05, 0.05, 0.025])
    s1, c1, s2, c2 = np.sin(w * t), np.cos(w * t), np.sin(2 * w * t), np.cos(2 * w * t)
    p = center + a * np.array([s1, c1 - 1, s2])
    dp = a * np.array([w * c1, -w * s1, 2 * w * c2])
    ddp = a * np.array([-w * w * s1, -w * w * c1, -4 * w * w * s2])
    return p, dp, ddp


def arm_tick(name: str, solver: str, ticks: int = 2500, warmup: int = 500) -> dict:
    """``ArmController.compute`` on arm ``name`` in MuJoCo, tracking :func:`_arm_circle`."""
    info = arms.arm_info(name)
    pin_model = arms.load_pinocchio(name)
    model = arms.load_mujoco(name)
    data = mujoco.MjData(model)
    bridge = StateBridge(pin_model, model)
    q0 = arms.ready_configuration(name)
    bridge.to_mujoco(q0, qpos=data.qpos, qvel=data.qvel)
    mujoco.mj_forward(model, data)
    robot = RobotModel(pin_model)
    # the Z1's simulated joint friction (1-2 N m) needs the integral term
    ki = 5000.0 if name == "z1" else 0.0
    ctl = ArmController(robot, info.ee_frame, q0, dt=model.opt.timestep, ee_ki=ki, solver=solver)
    robot.update(q0, np.zeros(robot.nv))
    start = robot.frame_placement(ctl.ee.frame_id).copy()
    tau = np.zeros(robot.nv)
    times, errors = [], []
    for i in range(warmup + ticks):
        p, dp, ddp = _arm_circle(i * model.opt.timestep, start.translation)
        ctl.set_target(pin.SE3(start.rotation, p), np.r_[dp, 0, 0, 0], np.r_[ddp, 0, 0, 0])
        q, v = bridge.to_pinocchio(data.qpos, data.qvel)
        t0 = time.perf_counter_ns()
        tau[robot.actuated_v] = ctl.compute(q, v)
        dt = time.perf_counter_ns() - t0
        bridge.ctrl_from_tau(tau, data.ctrl)
        mujoco.mj_step(model, data)
        if i >= warmup:
            times.append(dt)
            errors.append(float(np.linalg.norm(data.site(info.ee_frame).xpos - p)))
    return {
        "arm": name,
        "dof": int(robot.nv),
        "solver": solver,
        "compute": stats(times),
        "max_ee_error_m": max(errors),
        "fallbacks": int(ctl.fallbacks),
    }


#: runs of each arm row; the one with the lowest median is kept (another tenant's load
#: on this shared machine only ever adds time, and moves a single run's median by ~1.5x)
ARM_REPEATS = 3
#: runs of each part-1 case (the cases taking turns); the lowest-median one is kept
ID_REPEATS = 3


def arm_benchmark() -> dict:
    """Part 5: every arm with the default solver (DAQP) and with ProxQP.

    Each row runs :data:`ARM_REPEATS` times, the rows taking turns; the run with the
    lowest median is kept (its EE errors and fallbacks with it).
    """
    runs: dict[tuple[str, str], list[dict]] = {}
    for _ in range(ARM_REPEATS):
        for name in ARMS:
            for solver in ("daqp", "proxqp"):
                runs.setdefault((name, solver), []).append(arm_tick(name, solver))
    rows = [min(rs, key=lambda r: r["compute"]["median_us"]) for rs in runs.values()]
    worst = max(r["compute"]["median_us"] for r in rows if r["solver"] == "daqp")
    return {
        "rows": rows,
        "repeats": ARM_REPEATS,
        "target_us": TARGET_ARM_US,
        "worst_default_us": worst,
        "met": worst <= TARGET_ARM_US,
    }


# --------------------------------------------------------------------------- report
def machine() -> dict:
    """Describe the machine, the software versions and the code measured."""
    return {
        "platform": platform.platform(),
        "cpu": cpu_name(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "pinocchio": pin.__version__,
        "proxsuite": f"{proxsuite.__version__} ({BUILD.rsplit('.', 1)[-1]})",
        "numpy": np.__version__,
        "qpsolvers": qpsolvers.__version__,
        "daqp": package_version("daqp"),
        "pink": getattr(pink, "__version__", "not installed"),
        **code_state("wbc_qp"),
    }


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=path.parent, delete=False, suffix=".tmp") as f:
        f.write(text)
        tmp = f.name
    os.chmod(tmp, 0o644)  # NamedTemporaryFile makes it private
    os.replace(tmp, path)


def _us(s: dict) -> str:
    if not math.isfinite(s["median_us"]):
        return "-"
    return f"{s['median_us']:,.1f} / {s['p99_us']:,.1f}"


def _pink_verdict(ratio: float | None) -> str:
    if ratio is None:
        return "pink not measured."
    return f"{ratio:.2f}x, **{'met' if ratio <= TARGET_PINK_RATIO else 'not met'}**."


def _baseline_lines(r: dict) -> list[str]:
    """Return the lines on the speed-up over ``--baseline``'s walking tick (none without)."""
    base = r.get("baseline")
    if not base:
        return []
    walking = r["inverse_dynamics"][
        f"walking (v_x 0.4, yaw 0.5 after 0.5 s), {r['target']['default_solver']}"
    ]
    b = base["median_us"]
    ubs = b.get("update_build_solve", b["update"] + b["build"] + b["solve"])
    ours = base.get("ours_median_us")
    if ours is None:  # an older result: ours from the main timing
        now = walking["compute"]["median_us"]
        now_ubs = walking["update_build_solve"]["median_us"]
        how = f"lowest of {base['repeats']} medians"
    else:
        now = ours["compute"]
        now_ubs = ours.get("update_build_solve", ours["update"] + ours["build"] + ours["solve"])
        how = f"both in subprocesses taking turns, lowest of {base['repeats']} medians each"
    return [
        f"Against `{base['rev']}` (commit {base['commit'][:10]}), walking at its defaults, "
        f"same run ({how}): `compute` {now:,.1f} us vs "
        f"{b['compute']:,.1f} us ({b['compute'] / now:.2f}x faster); update + build + solve "
        f"{now_ubs:,.1f} vs {ubs:,.1f} us ({ubs / now_ubs:.2f}x).",
        "",
    ]


def _arm_baseline_lines(base: dict | None) -> list[str]:
    """Return the lines on the arms' speed-up over ``--arm-baseline`` (none without)."""
    if not base:
        return []
    ours, theirs = base["ours_median_us"], base["median_us"]
    rows = ", ".join(
        f"{n} {ours[n]:,.1f} vs {theirs[n]:,.1f} us ({theirs[n] / ours[n]:.2f}x)" for n in ours
    )
    return [
        "",
        f"Against `{base['rev']}` (commit {base['commit'][:10]}), same run (both in "
        f"subprocesses taking turns, lowest of {base['repeats']} medians each), `compute` "
        f"with DAQP: {rows}.",
    ]


def _side_by_side_lines(x: dict | None) -> list[str]:
    """Return the lines on the one-call walking tick against two calls (none without)."""
    if not x:
        return []
    one, two = x["one_call_step"], x["two_calls_step"]
    return [
        f"One call against two, same process, {x['ticks']} walking ticks each, the two "
        "controllers stepping in turn (each in its own scene): the locomotion kernel and the "
        "stance's lane as one call (`LeggedLane.run_walking`, the default) "
        f"{one['median_us']:,.1f} us per step (bridge + `compute`, median) against "
        f"{two['median_us']:,.1f} us as two calls ({x['ratio']:.3f}x); "
        f"{x['one_call_ticks']:,} of the {x['ticks']:,} ticks took the one call.",
        "",
    ]


def _breakdown_lines(b: dict | None) -> list[str]:
    """Render the walking tick's parts (``b``: :func:`breakdown_tick`'s) as a table."""
    if not b:
        return []
    lines = [
        "### Where a walking tick goes (default solver)",
        "",
        f"{b['ticks']} ticks, a separate run with a timer around each part's calls (~0.3 us "
        f"each): their sum per tick, {b['step_with_timers']['mean_us']:,.1f} us mean, "
        "exceeds the untimed step above. Per tick in [us].",
        "",
        "| part | what | mean | median | calls per tick |",
        "|---|---|---:|---:|---:|",
    ]
    for label, row in b["parts"].items():
        lines.append(
            f"| {label} | {row['what']} | {row['mean_us']:,.1f} | {row['median_us']:,.1f} | "
            f"{row['calls_per_tick']:.1f} |"
        )
    return [*lines, ""]


def markdown(r: dict) -> str:
    """Render the results as a markdown report."""
    m = r["machine"]
    lines = [
        "# Whole-body QP benchmark: B1 + Z1",
        "",
        f"- command: `{r['command']}`",
        f"- date: {r['date']}; load average at start {r['load_average_start']}, "
        f"at end {r['load_average_end']}",
        f"- machine: {m['cpu']}, {m['cpu_count']} CPUs, {m['platform']}",
        f"- python {m['python']}, mujoco {m['mujoco']}, pinocchio {m['pinocchio']}, proxsuite "
        f"{m['proxsuite']}, numpy {m['numpy']}, qpsolvers {m['qpsolvers']}, daqp {m['daqp']}, "
        f"pink {m['pink']}",
        f"- code: commit {m['git_commit']}, uncommitted changes in wbc_qp/: "
        f"{m['wbc_qp_uncommitted_changes']}",
        "",
        "## 1. Inverse-dynamics tick (LeggedManipulatorController.compute), MuJoCo scene",
        "",
        f"The walking command is sent every {COMMAND_TICKS}th tick (50 Hz), as a high level "
        "sends it; the controller holds it in between. "
        f"Each case ran {ID_REPEATS} times, the cases taking turns; the run with the lowest "
        "`compute` median is shown (another tenant's load on this shared machine only adds "
        "time; every run's median is in the JSON, `runs_compute_median_us`). "
        "Times in [us], median / p99. `mj_step` runs between ticks, untimed. A tick whose "
        "QP has the structure of an earlier one in its stance is built, solved and turned "
        "into torques by one kernel (the controller's lane, `LeggedLane`; *one-kernel "
        "ticks*); while the stance holds, that kernel and the locomotion kernel are one "
        "call (`LeggedLane.run_walking`), timed whole as build+solve (the locomotion "
        "kernel's time included); *update* is `RobotModel._update` (then without the "
        "frame batches, which that call runs); *build* and *solve* time the other ticks' "
        "separate calls, *build+solve* every tick either way (the lane's torques included). "
        "Each run is made twice, the two taking turns: once with those parts' timers (each "
        "adds ~1 us to the tick it sits in) for the parts' columns and *rest of compute* "
        "(compute less update+build+solve, in that run), and once with no timer inside "
        "`compute` for *compute (total)*, *step* and the real-time factor; *compute, part "
        "timers on* is the first run's.",
        "",
        "| case | ticks | contacts (ticks) | update | build | solve | build+solve "
        "| one-kernel ticks | update+build+solve "
        "| rest of compute (gait, references, recover) | compute, part timers on "
        "| compute (total) | step (bridge+compute) | solver iters | real-time factor "
        "| cold retries | relaxed ticks |",
        "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, c in r["inverse_dynamics"].items():
        contacts = ", ".join(f"{k}: {n}" for k, n in c["ticks_by_contacts"].items())
        lines.append(
            f"| {name} | {c['ticks']} | {contacts} | {_us(c['update'])} | {_us(c['build'])} | "
            f"{_us(c['solve'])} | {_us(c['build_solve'])} | {c['lane_ticks']} | "
            f"{_us(c['update_build_solve'])} | "
            f"{_us(c['rest_of_compute'])} | {_us(c['compute_part_timers'])} | "
            f"{_us(c['compute'])} | "
            f"{_us(c['step'])} | {c['solver_iterations_median']:.0f} | "
            f"{c['realtime_factor']:.1f}x | {c['cold_retries']} | {c['relaxed_ticks']} |"
        )
    t = r["target"]
    lines += [
        "",
        f"Targets with the default solver ({t['default_solver']}), medians: update+build+solve "
        f"<= {t['tick_us']:.0f} us (walking {t['walking_us']:,.1f}, standing "
        f"{t['standing_us']:,.1f}); whole `compute` tick walking <= {t['compute_us']:.0f} us "
        f"({t['walking_compute_us']:,.1f}; standing {t['standing_compute_us']:,.1f}); "
        f"closed-loop real-time factor >= {t['realtime_factor']:.0f}x "
        f"({t['walking_realtime_factor']:.1f}x): **{'met' if t['met'] else 'not met'}**.",
        "",
        f"Worst walking step (bridge + `compute`) of the timed ticks, default solver: "
        f"{t['walking_step_max_us']:,.0f} us (median {t['walking_step_us']:,.1f}).",
        "",
        f"Compiled against the pure-numpy reference path, walking, same run: `compute` "
        f"{t['walking_compute_us']:,.1f} us vs {t['reference_compute_us']:,.1f} us "
        f"({t['reference_compute_us'] / t['walking_compute_us']:.2f}x faster).",
        "",
        *_baseline_lines(r),
        *_side_by_side_lines(r.get("walk_lane_side_by_side")),
        *_breakdown_lines(r.get("breakdown")),
        "## 2./3. Differential IK: ours vs pink (same robot, tasks and EE targets)",
        "",
    ]
    ik = r["differential_ik"]
    lines += [
        f"{ik['ticks']} ticks, dt {ik['dt']} s, {len(IK_WAYPOINTS)} EE waypoints "
        "(target moves for half a segment, then holds). Per tick: kinematics update + "
        "QP build + solve (ours: `RobotModel.update_kinematics` + `build` + `solve`; pink: "
        "`Configuration.update` + `solve_ik`); integration untimed. Times in [us], "
        "median / p99.",
        "",
        "| solver | total | update | build+solve | total vs ours (DAQP) | final EE error [mm] "
        "| worst segment-end EE error [mm] | max EE path gap to ours [mm] | max foot drift [mm] "
        "| max joint-limit excess [rad] |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    ours = ik["runs"][0]["total"]["median_us"]
    for run in ik["runs"]:
        rest = run.get("solve_ik") or {
            "median_us": run["build"]["median_us"] + run["solve"]["median_us"],
            "p99_us": float("nan"),
        }
        rest_txt = _us(rest) if np.isfinite(rest["p99_us"]) else f"{rest['median_us']:,.1f} / -"
        lines.append(
            f"| {run['name']} | {_us(run['total'])} | {_us(run['update'])} | {rest_txt} | "
            f"{run['total']['median_us'] / ours:.2f}x | {1e3 * run['final_ee_error_m']:.2f} | "
            f"{1e3 * max(run['ee_error_end_of_segments_m']):.2f} | "
            f"{1e3 * run['max_ee_path_gap_to_ours_m']:.2f} | {1e3 * run['max_foot_drift_m']:.3f} | "
            f"{run['max_joint_limit_violation_rad']:.1e} |"
        )
    lines += [
        "",
        "Equivalence: pink cost = sqrt(our weight), pink gain alpha = our ik_gain x dt, same "
        "Tikhonov damping; the feet are hard equalities in both (pink `constraints=`, a "
        "FrameTask restricted to its 3 position rows, gain 0). Differences: pink's frame "
        "errors are body-frame SE(3) logs (ours: world-axes position + log3; the base task "
        "in the heading frame). Both updates compute kinematics and Jacobians only. For "
        "ours, build+solve is the sum of the two medians.",
        "",
        f"Target: ours (DaqpSolver) / pink (daqp) <= {TARGET_PINK_RATIO:.2f}x: "
        + _pink_verdict(ik.get("pink_ratio")),
        *[f"- note: {n}" for n in ik["notes"]],
        "",
        "## 4. Solvers on the same inverse-dynamics QPs (recorded while walking)",
        "",
    ]
    rep = r["solver_replay"]
    sizes = ", ".join(f"{n}x(eq {e}, in {i})" for n, e, i in rep["sizes_n_neq_nin"])
    lines += [
        f"{rep['problems']} QPs in tick order, the solvers taking turns on each (sizes n x "
        f"(eq, ineq): {sizes}); DaqpSolver eliminates the equality rows first (by default; "
        "the row after it gives DAQP the whole problem); ProxQP at "
        f"the controller's eps_abs {rep['eps_abs']:g}. dx = max |x - x_ref| per QP (x: "
        "accelerations [rad/s^2, m/s^2] and forces [N]), objective excess = f(x) - f(x_ref), "
        f"against the reference {rep['reference']}; problem data conversion untimed.",
        "",
        "| solver | median [us] | p99 [us] | vs persistent | median dx | max dx | QPs dx > 1e-3 "
        "| max objective excess | max violation | failed |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    base = next(iter(rep["rows"].values()))["median_us"]
    for name, row in rep["rows"].items():
        lines.append(
            f"| {name} | {row['median_us']:,.1f} | {row['p99_us']:,.1f} | "
            f"{row['median_us'] / base:.2f}x | {row['median_dx']:.1e} | {row['max_dx']:.1e} | "
            f"{row['qps_dx_over_1e_3']} | "
            f"{row['max_objective_excess']:.1e} | {row['max_violation']:.1e} | {row['failed']} |"
        )
    split = rep.get("daqp_split") or {}
    if split.get("setup_median_us") is not None:
        lines += [
            "",
            f"DAQP by its own clock (the same QPs through its Python wrapper, which reports "
            f"it): {split['setup_median_us']:.1f} us (median) setting the problem up, "
            f"{split['solve_mean_us']:.1f} us (mean) in its active-set iterations "
            f"({split['iterations_mean']:.1f} per QP on average); the rest of DaqpSolver's "
            "time above is the stacking, the call and the answer's check.",
        ]
    arm = r["arms"]
    lines += [
        "",
        "## 5. Fixed-base arms: `ArmController.compute` in MuJoCo",
        "",
        "A 5 cm Lissajous EE target at 0.25 Hz, torque control at 500 Hz; 2500 timed ticks "
        f"after 500, the lowest-median run of {arm.get('repeats', 1)} (the rows taking turns). "
        "Times in [us], median / p99; EE error in [mm] (max over the timed ticks).",
        "",
        "| arm | dof | solver | compute | max EE error [mm] | fallbacks |",
        "|---|---:|---|---:|---:|---:|",
        *[
            f"| {a['arm']} | {a['dof']} | {a['solver']} | {_us(a['compute'])} | "
            f"{1e3 * a['max_ee_error_m']:.2f} | {a['fallbacks']} |"
            for a in arm["rows"]
        ],
        "",
        f"Target: `compute` <= {arm['target_us']:.0f} us with the default solver (daqp) on "
        f"every arm (worst {arm['worst_default_us']:.1f}): "
        f"**{'met' if arm['met'] else 'not met'}**.",
        *_arm_baseline_lines(arm.get("baseline")),
    ]
    lines += [
        "",
        "Other processes' CPU load during each part (share of all CPUs, from /proc/stat): "
        + ", ".join(f"{k} {v:.0%}" for k, v in r["other_load"].items())
        + ".",
        "",
    ]
    return "\n".join(lines)


def main(cfg: BenchConfig) -> dict:
    """Run the benchmark, print the report and write the results."""
    if cfg.walk_ticks < 2000 or cfg.stand_ticks < 2000:
        raise ValueError("walk_ticks and stand_ticks must be >= 2000")
    if cfg.ik_segment_ticks < 4 or cfg.replay_ticks < 1 or cfg.ik_dt <= 0:
        raise ValueError("ik_segment_ticks must be >= 4, replay_ticks >= 1 and ik_dt > 0")
    if cfg.idle_wait > 0 and wait_for_idle(cfg.idle_wait) >= 0.1:
        print(f"warning: other processes still load the CPUs after {cfg.idle_wait} s")
    load_start = [round(x, 2) for x in os.getloadavg()]
    other: dict[str, float] = {}
    default = LeggedManipulatorConfig.__dataclass_fields__["solver"].default
    walk, stand = "walking (v_x 0.4, yaw 0.5 after 0.5 s)", "standing (EE target held)"
    cases = [
        (f"{walk}, {solver}", f"walking, {solver}", _walk_command, False, solver)
        for solver in SOLVERS
    ] + [
        (f"{stand}, {solver}", f"standing, {solver}", _stand_command, False, solver)
        for solver in SOLVERS
    ]
    cases.append(
        (f"{walk}, {default}, reference path", f"walking, {default}, reference path",
         _walk_command, True, default)
    )  # fmt: skip
    runs: dict[str, list[tuple[dict, float]]] = {}
    for _ in range(ID_REPEATS):  # the cases taking turns; each one's lowest-median run kept
        for row, what, command, reference_path, solver in cases:
            warmup, ticks = (
                (cfg.walk_warmup, cfg.walk_ticks)
                if command is _walk_command
                else (cfg.stand_warmup, cfg.stand_ticks)
            )
            with (
                OtherLoad() as load,
                _compiled.reference_path() if reference_path else contextlib.nullcontext(),
            ):
                r = id_tick(command, warmup, ticks, options={"solver": solver})
                whole = id_tick(command, warmup, ticks, options={"solver": solver}, parts=False)
            runs.setdefault(row, []).append((r, whole))
            other[what] = max(other.get(what, 0.0), load.fraction)
    id_rows: dict[str, dict] = {}
    for row, rs in runs.items():
        # the parts from the timed-parts run, the whole tick from the run with no timer
        # inside compute; of each kind the run with the lowest compute median
        best = dict(min((r for r, _ in rs), key=lambda x: x["compute"]["median_us"]))
        whole = min((w for _, w in rs), key=lambda x: x["compute"]["median_us"])
        best["compute_part_timers"] = best["compute"]
        best["step_part_timers"] = best["step"]
        best["realtime_factor_part_timers"] = best["realtime_factor"]
        best["compute"], best["step"] = whole["compute"], whole["step"]
        best["realtime_factor"] = whole["realtime_factor"]
        best["runs_compute_median_us"] = [w["compute"]["median_us"] for _, w in rs]
        best["runs_compute_part_timers_median_us"] = [r["compute"]["median_us"] for r, _ in rs]
        id_rows[row] = best
    reference = id_rows[f"{walk}, {default}, reference path"]
    with OtherLoad() as load:
        breakdown = breakdown_tick(cfg.walk_warmup, cfg.walk_ticks)
    other["walking, breakdown"] = load.fraction
    with OtherLoad() as load:
        side = walk_lane_side_by_side(cfg.walk_warmup, cfg.walk_ticks)
    other["walking, one call vs two"] = load.fraction
    walking = id_rows[f"walking (v_x 0.4, yaw 0.5 after 0.5 s), {default}"]
    standing = id_rows[f"standing (EE target held), {default}"]
    recorded = id_tick(
        _walk_command,
        cfg.walk_warmup,
        cfg.walk_ticks,
        record=cfg.replay_ticks,
        options={"solver": "proxqp"},
    )
    with OtherLoad() as load:
        replay = solver_replay(recorded["problems"], recorded["eps_abs"])
    other["solver replay"] = load.fraction
    replay["eps_abs"] = recorded["eps_abs"]
    with OtherLoad() as load:
        ik = ik_benchmark(cfg)
    other["differential IK"] = load.fraction
    with OtherLoad() as load:
        arm = arm_benchmark()
    other["arms"] = load.fraction
    base = None
    if cfg.baseline is not None:  # (no OtherLoad: its subprocess is the load)
        base = baseline_tick(cfg.baseline, cfg.walk_warmup, cfg.walk_ticks)
    if cfg.arm_baseline is not None:
        arm["baseline"] = baseline_arms(cfg.arm_baseline)
    walk_us = walking["update_build_solve"]["median_us"]
    stand_us = standing["update_build_solve"]["median_us"]
    result = {
        "command": shlex.join([Path(sys.executable).name, *sys.argv]),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": machine(),
        "load_average_start": load_start,
        "load_average_end": [round(x, 2) for x in os.getloadavg()],
        "other_load": {k: round(v, 3) for k, v in other.items()},
        "config": {
            k: str(v) if isinstance(v, Path) else v for k, v in dataclasses.asdict(cfg).items()
        },
        "inverse_dynamics": id_rows,
        "target": {
            "default_solver": default,
            "tick_us": TARGET_TICK_US,
            "compute_us": TARGET_COMPUTE_US,
            "realtime_factor": TARGET_REALTIME_FACTOR,
            "walking_realtime_factor": walking["realtime_factor"],
            "walking_us": walk_us,
            "standing_us": stand_us,
            "walking_compute_us": walking["compute"]["median_us"],
            "walking_step_us": walking["step"]["median_us"],
            "walking_step_max_us": walking["step"]["max_us"],
            "standing_compute_us": standing["compute"]["median_us"],
            "reference_compute_us": reference["compute"]["median_us"],
            "met": max(walk_us, stand_us) <= TARGET_TICK_US
            and walking["compute"]["median_us"] <= TARGET_COMPUTE_US
            and walking["realtime_factor"] >= TARGET_REALTIME_FACTOR,
        },
        "breakdown": breakdown,
        "walk_lane_side_by_side": side,
        "baseline": base,
        "differential_ik": ik,
        "solver_replay": replay,
        "arms": arm,
    }
    report = markdown(result)
    print(report)
    _write_atomic(cfg.out_dir / "wbc.json", json.dumps(result, indent=2) + "\n")
    _write_atomic(cfg.out_dir / "wbc.md", report)
    return result


if __name__ == "__main__":
    main(tyro.cli(BenchConfig))

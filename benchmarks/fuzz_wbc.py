"""Fuzz the whole-body controllers: random ticks without physics, counting what went wrong.

    python benchmarks/fuzz_wbc.py --ticks 1000000 --seed 0     # --help for the options

Every tick draws a random state near the nominal one and hands it to the controller's
``compute``; nothing is simulated. ``legged_share`` of the ticks go to the B1 + Z1
:class:`~wbc_qp.controllers.LeggedManipulatorController` (built by
``robots.b1z1.wbc.B1Z1WholeBodyController``), the rest to an
:class:`~wbc_qp.controllers.ArmController` on a fixed-base arm of ``robots.arms``.

- **State**: ``q = integrate(q_nominal, dq)`` with Gaussian ``dq`` on the base position,
  base orientation and joints, Gaussian base and joint velocities; a ``rough_fraction``
  of the ticks scales the noise by ``rough_scale``.
- **Legged commands**, per segment of ``segment_ticks`` ticks: standing (zero velocity)
  or walking (``v_x``, ``yaw_rate`` drawn past the clipping ranges), so the gait
  scheduler switches between stand and trot and the contact mode changes; a new
  end-effector target (near the nominal, or far and unreachable) half the time; the
  gripper; now and then the full-body / locked-base mode. Per tick, rarely, an
  ``ee_delta`` (sometimes large).
- **Arm targets**, per segment: the pose of a random configuration near the ready one
  (reachable) or a far, randomly rotated pose (unreachable); random target velocity and
  acceleration half the time.

Counted per controller: NaN or infinite torques (goal 0), torques above the limits,
exceptions (every input is valid: goal 0), statuses and fallbacks (``"qp_failed"``),
relaxed solves and cold retries, and *unchecked answers* (goal 0): solver answers
returned as ok whose constraint violation, recomputed here from the solution with
``QPProblem.violation``, exceeds the solver's ``check_tolerance``. The recheck wraps the
controller's ``solver.solve`` on the instance (the library is not modified); its time is
left out of ``ticks_per_s``, which counts the controller's ``compute`` only.

The same seed gives the same counts. Results go to ``<out_dir>/fuzz_wbc.json`` and
``<out_dir>/fuzz_wbc.md``, written atomically, with the command, the machine and the date.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import os
import platform
import shlex
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import pinocchio as pin
import tyro

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import (  # noqa: E402
    code_state,
    cpu_name,
    load_average,
    machine_info,
    package_version,
)

from robots import arms, b1z1  # noqa: E402
from robots.b1z1.wbc import B1Z1WholeBodyController  # noqa: E402
from wbc_qp.controllers import ArmController, LeggedManipulatorController  # noqa: E402
from wbc_qp.model import RobotModel  # noqa: E402
from wbc_qp.solvers.solution import QPSolution  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
#: Most exception messages kept per controller (the counts cover them all).
MAX_EXAMPLES = 5
#: Nominal end-effector target of the B1 + Z1 in the heading frame [m].
LEGGED_EE_NOMINAL = np.array([0.6, 0.0, 0.7])


@dataclass(frozen=True)
class FuzzConfig:
    """Options of the controller fuzz benchmark."""

    ticks: int = 1_000_000
    """Controller ticks in all, split between the two controllers (>= 2)."""
    seed: int = 0
    """Seed of every random draw (the same seed gives the same counts)."""
    legged_share: float = 0.8
    """Share of the ticks given to the legged controller, in (0, 1)."""
    arm: Literal["z1", "panda", "ur5"] = "z1"
    """Fixed-base arm of ``robots.arms`` for the ArmController."""
    base_position_noise: float = 0.02
    """Std of the base position perturbation in [m]."""
    base_rotation_noise: float = 0.05
    """Std of the base orientation perturbation in [rad] (per axis)."""
    joint_noise: float = 0.05
    """Std of the joint position perturbation in [rad] / [m]."""
    base_velocity_noise: float = 0.2
    """Std of the base linear [m/s] and angular [rad/s] velocities."""
    joint_velocity_noise: float = 0.5
    """Std of the joint velocities in [rad/s] / [m/s]."""
    rough_fraction: float = 0.02
    """Share of the ticks whose state noise is scaled by ``rough_scale``."""
    rough_scale: float = 5.0
    """Noise scale of the rough ticks."""
    segment_ticks: tuple[int, int] = (100, 600)
    """Range of a command segment's length in ticks (standing needs > 250 to settle)."""
    far_target_fraction: float = 0.3
    """Share of the new end-effector targets drawn far (mostly unreachable)."""
    ee_delta_rate: float = 0.01
    """Per-tick probability of an ``ee_delta`` command (legged)."""
    progress: bool = True
    """Print a progress line every tenth of each controller's ticks."""
    out_dir: Path = RESULTS
    """Where fuzz_wbc.json and fuzz_wbc.md go."""


# --------------------------------------------------------------------------- checks
class AnswerCheck:
    """Recheck every answer a solver returns as ok, through its public ``solve``.

    Wraps ``solver.solve`` on the instance (restored by :meth:`remove`). An answer is
    *unchecked* when it comes back ok with a non-finite ``x`` or with a constraint
    violation of its problem above the solver's ``check_tolerance``. Where the solver
    lacks that interface, ``available`` is False and only statuses are counted.
    """

    def __init__(self, solver: object) -> None:
        self.solver = solver
        self.tolerance = getattr(solver, "check_tolerance", None)
        self.available = callable(getattr(solver, "solve", None)) and self.tolerance is not None
        self.solves = self.ok = self.failed = self.cold = self.unchecked = 0
        self.max_ok_violation = 0.0
        self.seconds = 0.0
        if self.available:
            self._solve = solver.solve
            try:
                solver.solve = self._checked
            except AttributeError:  # no instance attributes (slots)
                self.available = False

    def _checked(self, problem):
        sol = self._solve(problem)
        self.record(problem, sol)
        return sol

    def record(self, problem, sol) -> None:
        """Count one solve of ``problem`` and recheck its answer ``sol`` when ok."""
        t0 = time.perf_counter()
        self.solves += 1
        self.cold += bool(getattr(sol, "cold_retry", False))
        if getattr(sol, "ok", False):
            self.ok += 1
            x = getattr(sol, "x", None)
            violation = (
                float(problem.violation(x))
                if x is not None and np.isfinite(x).all()
                else float("inf")
            )
            self.max_ok_violation = max(self.max_ok_violation, violation)
            self.unchecked += not violation <= self.tolerance
        else:
            self.failed += 1
        self.seconds += time.perf_counter() - t0

    def remove(self) -> None:
        """Put the solver's own ``solve`` back."""
        if self.available:
            del self.solver.solve

    def counts(self, ticks: int) -> dict:
        """Return the solver-level counts over ``ticks`` ticks (None where not available)."""
        if not self.available or (ticks and not self.solves):
            why = "no instance solve to wrap" if not self.available else "solve never called"
            return {
                "solver": type(self.solver).__name__,
                "answer_check": f"unavailable ({why})",
                "unchecked_answers": None,
            }
        return {
            "solver": type(self.solver).__name__,
            "answer_check": "violation recomputed from each ok solution",
            "check_tolerance": self.tolerance,
            "solves": self.solves,
            "solves_ok": self.ok,
            "solves_failed": self.failed,
            "solver_cold_retries": self.cold,
            "unchecked_answers": self.unchecked,
            "max_ok_violation": self.max_ok_violation,
        }


class Tally:
    """Counts of one controller's ticks."""

    def __init__(self, tau_max: np.ndarray) -> None:
        self.tau_max = tau_max
        self.ticks = self.nan = self.over_limit = 0
        self.statuses: Counter[str] = Counter()
        self.exceptions: Counter[str] = Counter()
        self.examples: list[str] = []
        self.seconds = 0.0
        self.durations: list[float] = []

    def run(self, tick: int, compute: Callable[[], tuple[np.ndarray, str]]) -> None:
        """Time ``compute`` (returning torques and status) and count its outcome."""
        self.ticks += 1
        t0 = time.perf_counter()
        try:
            tau, status = compute()
        except Exception as exc:  # noqa: BLE001 - counted: valid input must not raise
            self._timed(t0)
            name = type(exc).__name__
            self.exceptions[name] += 1
            if len(self.examples) < MAX_EXAMPLES:
                self.examples.append(f"tick {tick}: {name}: {exc}")
            return
        self._timed(t0)
        self.statuses[status] += 1
        tau = np.asarray(tau, dtype=float)
        if not np.isfinite(tau).all():
            self.nan += 1
        elif (np.abs(tau) > self.tau_max * (1 + 1e-12)).any():
            self.over_limit += 1

    def _timed(self, t0: float) -> None:
        dt = time.perf_counter() - t0
        self.seconds += dt
        self.durations.append(dt)

    def counts(self, check: AnswerCheck, wall: float) -> dict:
        """Return the tick-level counts, with the solver check's and the timing."""
        compute_s = max(self.seconds - check.seconds, 1e-12)
        us = 1e6 * np.asarray(self.durations or [np.nan])
        return {
            "ticks": self.ticks,
            "nan_torques": self.nan,
            "torques_over_limit": self.over_limit,
            "exceptions": sum(self.exceptions.values()),
            "exceptions_by_type": dict(sorted(self.exceptions.items())),
            "exception_examples": self.examples,
            "statuses": dict(sorted(self.statuses.items())),
            "fallbacks": self.statuses.get("qp_failed", 0),
            **check.counts(self.ticks),
            "compute_s": round(compute_s, 3),
            "wall_s": round(wall, 3),
            "ticks_per_s": round(self.ticks / compute_s, 1),
            "tick_us": {
                "median": round(float(np.median(us)), 1),
                "p99": round(float(np.percentile(us, 99)), 1),
                "max": round(float(us.max()), 1),
            },
        }


# --------------------------------------------------------------------------- draws
def random_state(
    cfg: FuzzConfig, rng: np.random.Generator, model: pin.Model, q0: np.ndarray, n_base: int
) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(q, v)`` near ``(q0, 0)``: Gaussian tangent perturbation and velocities."""
    scale = cfg.rough_scale if rng.random() < cfg.rough_fraction else 1.0
    std_q = np.full(model.nv, cfg.joint_noise)
    std_v = np.full(model.nv, cfg.joint_velocity_noise)
    if n_base:
        std_q[:3], std_q[3:6] = cfg.base_position_noise, cfg.base_rotation_noise
        std_v[:6] = cfg.base_velocity_noise
    q = pin.integrate(model, q0, scale * std_q * rng.standard_normal(model.nv))
    v = scale * std_v * rng.standard_normal(model.nv)
    return q, v


def random_rotation(rng: np.random.Generator, angle: float) -> np.ndarray:
    """Return a rotation of Gaussian rotation vector (std ``angle`` [rad] per axis)."""
    return pin.exp3(angle * rng.standard_normal(3))


def _segment(cfg: FuzzConfig, rng: np.random.Generator) -> int:
    lo, hi = cfg.segment_ticks
    return int(rng.integers(lo, hi + 1))


# --------------------------------------------------------------------------- legged
def _legged_segment(
    cfg: FuzzConfig, rng: np.random.Generator, ctl: LeggedManipulatorController
) -> None:
    """Draw one segment's command: stand or walk, EE target, gripper, body mode."""
    if rng.random() < 0.4:
        v_x = yaw_rate = 0.0
    else:
        v_x, yaw_rate = rng.uniform(-1.0, 1.0), rng.uniform(-1.5, 1.5)
    kw: dict = dict(v_x=v_x, yaw_rate=yaw_rate, gripper=rng.uniform(-0.5, 1.5))
    if rng.random() < 0.5:
        if rng.random() < cfg.far_target_fraction:
            p = rng.uniform([-3.0, -3.0, -1.0], [3.0, 3.0, 3.0])
        else:
            p = LEGGED_EE_NOMINAL + 0.15 * rng.standard_normal(3)
        kw["ee_target"] = pin.SE3(random_rotation(rng, 0.5), p)
    ctl.set_command(**kw)
    if rng.random() < 0.1:
        ctl.set_mode(not ctl.non_full_body)


def fuzz_legged(cfg: FuzzConfig, ticks: int, rng: np.random.Generator) -> dict:
    """Run ``ticks`` random ticks of the B1 + Z1 legged controller."""
    t_wall = time.perf_counter()
    wbc = B1Z1WholeBodyController(b1z1.robot_spec().compile())
    ctl, robot = wbc.controller, wbc.robot
    q0 = b1z1.stand_configuration(robot.model)
    tally = Tally(robot.tau_max[robot.actuated_v])
    check = AnswerCheck(ctl.solver)
    relaxed: Counter[int] = Counter()
    stances: Counter[str] = Counter()
    contacts: Counter[int] = Counter()
    cold = projected = 0
    left = 0
    out = None

    lane_ticks = [0]

    def compute() -> tuple[np.ndarray, str]:
        nonlocal out
        before = {st: lane.solution for st, lane in ctl._lanes.items()}
        out = ctl.compute(q, v)
        for st, lane in ctl._lanes.items():
            if lane.solution is not None and lane.solution is not before.get(st):
                # solved in the controller's one-kernel lane, without solver.solve:
                # recheck its answer on the lane's problem the same way
                check.record(lane.problem, lane.solution)
                lane_ticks[0] += 1
        return out.tau, out.status

    for i in range(ticks):
        if left == 0:
            _legged_segment(cfg, rng, ctl)
            left = _segment(cfg, rng)
        left -= 1
        if rng.random() < cfg.ee_delta_rate:
            big = rng.random() < 0.3
            d = np.r_[(0.5 if big else 0.01) * rng.standard_normal(3),
                      (1.0 if big else 0.05) * rng.standard_normal(3)]  # fmt: skip
            ctl.set_command(v_x=ctl.v_x, yaw_rate=ctl.yaw_rate, ee_delta=d)
        q, v = random_state(cfg, rng, robot.model, q0, robot.n_base)
        out = None
        tally.run(i, compute)
        if out is not None:
            relaxed[int(out.relaxed)] += 1
            stances["+".join(out.stance) or "none"] += 1
            contacts[len(out.stance)] += 1
            cold += bool(out.cold_retry)
            projected += bool(out.projected)
        _progress(cfg, "legged", i, ticks, tally)
    check.remove()
    return {
        "controller": "LeggedManipulatorController (B1 + Z1)",
        **tally.counts(check, time.perf_counter() - t_wall),
        "relaxed": {str(k): n for k, n in sorted(relaxed.items())},
        "outputs_cold_retry_or_relaxed": cold,
        "ee_targets_projected": projected,
        "ticks_by_contacts": {str(k): n for k, n in sorted(contacts.items())},
        "ticks_by_stance": dict(sorted(stances.items())),
        "lane_ticks": lane_ticks[0],
    }


# --------------------------------------------------------------------------- arm
def _arm_target(
    cfg: FuzzConfig, rng: np.random.Generator, ctl: ArmController, q0: np.ndarray, fid: int
) -> None:
    """Set a random EE target: reachable (a pose near the ready one) or far."""
    robot = ctl.robot
    if rng.random() < cfg.far_target_fraction:
        direction = rng.standard_normal(3)
        p = direction / np.linalg.norm(direction) * rng.uniform(1.0, 3.0)
        pose = pin.SE3(random_rotation(rng, 2.0), p)
    else:
        q = pin.integrate(robot.model, q0, 0.3 * rng.standard_normal(robot.nv))
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, q)
        pose = data.oMf[fid].copy()
    vel = 0.2 * rng.standard_normal(6) if rng.random() < 0.5 else None
    acc = 1.0 * rng.standard_normal(6) if rng.random() < 0.3 else None
    ctl.set_target(pose, vel, acc)


def fuzz_arm(cfg: FuzzConfig, ticks: int, rng: np.random.Generator) -> dict:
    """Run ``ticks`` random ticks of the ArmController on ``cfg.arm``."""
    t_wall = time.perf_counter()
    info = arms.arm_info(cfg.arm)
    robot = RobotModel(arms.load_pinocchio(cfg.arm))
    q0 = arms.ready_configuration(cfg.arm)
    ctl = ArmController(robot, info.ee_frame, q0)
    fid = robot.frame_id(info.ee_frame)
    tally = Tally(robot.tau_max[robot.actuated_v])
    check = AnswerCheck(ctl.solver)
    cold = left = 0
    lane_ticks = [0]

    def compute() -> tuple[np.ndarray, str]:
        before = check.solves
        out = ctl.compute(q, v), ctl.status
        lane = ctl._arm_lane
        if check.solves == before and lane is not None:
            lane_ticks[0] += 1
            # the controller's one-kernel tick solved the QP in its own kernel, without
            # solver.solve: recheck its answer (the last solution, on the lane's problem)
            ok = ctl.status == "ok"
            check.record(lane.problem, QPSolution(ctl._last_x if ok else None, ok, ctl.status))
        return out

    for i in range(ticks):
        if left == 0:
            _arm_target(cfg, rng, ctl, q0, fid)
            left = _segment(cfg, rng)
        left -= 1
        q, v = random_state(cfg, rng, robot.model, q0, 0)
        tally.run(i, compute)
        cold += bool(ctl.cold_retry)
        _progress(cfg, "arm", i, ticks, tally)
    check.remove()
    counts = tally.counts(check, time.perf_counter() - t_wall)
    return {
        "controller": f"ArmController ({cfg.arm}, fixed base)",
        **counts,
        "fallbacks_counter": ctl.fallbacks,
        "lane_ticks": lane_ticks[0],
        "fallbacks_counter_agrees": ctl.fallbacks == counts["fallbacks"],
        "outputs_cold_retry": cold,
    }


def _progress(cfg: FuzzConfig, name: str, i: int, ticks: int, tally: Tally) -> None:
    step = max(ticks // 10, 1)
    if cfg.progress and (i + 1) % step == 0:
        print(
            f"{name}: {i + 1}/{ticks} ticks, {tally.nan} NaN, "
            f"{tally.statuses.get('qp_failed', 0)} qp_failed, "
            f"{sum(tally.exceptions.values())} exceptions, {tally.seconds:.1f} s",
            file=sys.stderr,
            flush=True,
        )


# --------------------------------------------------------------------------- report
def machine(load_start: tuple[float, float, float]) -> dict:
    """Describe the machine, the library versions and the code measured."""
    return {
        "cpu": cpu_name(),
        **machine_info(
            load_start,
            python=platform.python_version(),
            numpy=np.__version__,
            pinocchio=pin.__version__,
            proxsuite=package_version("proxsuite"),
            mujoco=package_version("mujoco"),
        ),
        **code_state("wbc_qp"),
    }


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=path.parent, delete=False, suffix=".tmp") as f:
        f.write(text)
        tmp = f.name
    os.chmod(tmp, 0o644)  # NamedTemporaryFile makes it private
    os.replace(tmp, path)


def _load(avg: tuple[float, ...]) -> str:
    return "[" + ", ".join(f"{x:.2f}" for x in avg) + "]"


def _dict(d: dict) -> str:
    return ", ".join(f"{k}: {v:,}" for k, v in d.items()) or "none"


def markdown(r: dict) -> str:
    """Render the results as a markdown report."""
    m, t = r["machine"], r["totals"]
    lines = [
        "# Fuzz of the whole-body controllers (random ticks, no physics)",
        "",
        f"- command: `{r['command']}`",
        f"- date: {r['date']}; load average at start {_load(m['load_avg_start'])}, "
        f"at end {_load(m['load_avg'])}",
        f"- machine: {m['cpu']}, {m['cpus']} CPUs, {m['platform']}",
        f"- python {m['python']}, numpy {m['numpy']}, pinocchio {m['pinocchio']}, "
        f"proxsuite {m['proxsuite']}, mujoco {m['mujoco']}",
        f"- code: commit {m['git_commit']}, uncommitted changes in wbc_qp/: "
        f"{m['wbc_qp_uncommitted_changes']}",
        f"- seed {r['config']['seed']}, {t['ticks']:,} ticks in {r['wall_s']:,.1f} s",
        "",
        f"Goals: NaN/inf torques 0 (**{t['nan_torques']}**), unchecked solver answers 0 "
        f"(**{t['unchecked_answers']}**), exceptions on valid input 0 "
        f"(**{t['exceptions']}**): **{'met' if r['met'] else 'not met'}**. "
        f"Fallbacks (`qp_failed`, the documented safe command): {t['fallbacks']:,}.",
        "",
        "| controller | solver | ticks | NaN/inf torques | unchecked answers "
        "| fallbacks (qp_failed) | exceptions | torques over limit | solves (ok / failed) "
        "| solver cold retries "
        "| max ok violation | ticks/s (compute) | tick [us] median / p99 / max |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for c in r["controllers"].values():
        tu = c["tick_us"]
        solves = (
            f"{c['solves_ok']:,} / {c['solves_failed']:,}" if c.get("solves") is not None else "-"
        )
        lines.append(
            f"| {c['controller']} | {c['solver']} | {c['ticks']:,} | {c['nan_torques']} | "
            f"{c['unchecked_answers']} | {c['fallbacks']:,} | {c['exceptions']} | "
            f"{c['torques_over_limit']} | {solves} | {c.get('solver_cold_retries', '-')} | "
            f"{c.get('max_ok_violation', float('nan')):.1e} | {c['ticks_per_s']:,.0f} | "
            f"{tu['median']:,.0f} / {tu['p99']:,.0f} / {tu['max']:,.0f} |"
        )
    legged, arm = r["controllers"]["legged"], r["controllers"]["arm"]
    lines += [
        "",
        f"Legged: relaxed solves by level {_dict(legged['relaxed'])}; outputs with "
        f"`cold_retry` (cold re-solve or relaxed) {legged['outputs_cold_retry_or_relaxed']:,}; "
        f"EE targets projected {legged['ee_targets_projected']:,}; ticks by stance legs "
        f"{_dict(legged['ticks_by_contacts'])}; by stance set {_dict(legged['ticks_by_stance'])}; "
        f"QPs built, solved and turned into torques by one of the controller's per-stance "
        f"kernels (their answers rechecked the same way) {legged.get('lane_ticks', 0):,}.",
        "",
        f"Arm: `ArmController.fallbacks` = {arm['fallbacks_counter']:,} "
        f"(agrees with the `qp_failed` statuses: {arm['fallbacks_counter_agrees']}); "
        f"ticks whose solve needed a cold retry {arm['outputs_cold_retry']:,}; ticks built, "
        f"solved and turned into torques by the controller's one kernel (its answers "
        f"rechecked the same way) {arm.get('lane_ticks', 0):,}.",
        "",
        "An *unchecked answer* is a solve returned as ok whose constraint violation, "
        "recomputed here from the solution (`QPProblem.violation`), exceeds the solver's "
        "`check_tolerance`. ticks/s counts the controllers' `compute` time only (state "
        "draws and the recheck left out); the tick times include the recheck (a few us).",
    ]
    for c in r["controllers"].values():
        for e in c["exception_examples"]:
            lines.append(f"- {c['controller']} exception: {e}")
    lines.append("")
    return "\n".join(lines)


def main(cfg: FuzzConfig) -> dict:
    """Run the fuzz, print the report and write the results."""
    if cfg.ticks < 2:
        raise ValueError(f"ticks must be >= 2; got {cfg.ticks}")
    if not 0.0 < cfg.legged_share < 1.0:
        raise ValueError(f"legged_share must be in (0, 1); got {cfg.legged_share}")
    lo, hi = cfg.segment_ticks
    if not 1 <= lo <= hi:
        raise ValueError(f"segment_ticks must be (lo, hi) with 1 <= lo <= hi; got {lo, hi}")
    load_start = load_average()
    t0 = time.perf_counter()
    n_legged = min(max(round(cfg.ticks * cfg.legged_share), 1), cfg.ticks - 1)
    rng_legged, rng_arm = (
        np.random.default_rng(s) for s in np.random.SeedSequence(cfg.seed).spawn(2)
    )
    controllers = {
        "legged": fuzz_legged(cfg, n_legged, rng_legged),
        "arm": fuzz_arm(cfg, cfg.ticks - n_legged, rng_arm),
    }
    keys = ("ticks", "nan_torques", "unchecked_answers", "fallbacks", "exceptions")
    totals = {
        k: (
            None
            if any(c[k] is None for c in controllers.values())
            else sum(c[k] for c in controllers.values())
        )
        for k in keys
    }
    result = {
        "command": shlex.join([Path(sys.executable).name, *sys.argv]),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": machine(load_start),
        "config": {
            k: str(v) if isinstance(v, Path) else v for k, v in dataclasses.asdict(cfg).items()
        },
        "wall_s": round(time.perf_counter() - t0, 3),
        "totals": totals,
        "met": totals["nan_torques"] == 0
        and totals["unchecked_answers"] == 0
        and totals["exceptions"] == 0,
        "controllers": controllers,
    }
    report = markdown(result)
    print(report)
    _write_atomic(cfg.out_dir / "fuzz_wbc.json", json.dumps(result, indent=2) + "\n")
    _write_atomic(cfg.out_dir / "fuzz_wbc.md", report)
    return result


if __name__ == "__main__":
    main(tyro.cli(FuzzConfig))

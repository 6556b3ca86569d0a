"""Where a high-level env step's time goes: one core's cost per env-step, by component.

``bench_train.py`` gives the throughput; this script splits it. It runs one worker's
share of the default training envs (16, one process, one torch thread, the training
policy's sampled actions, as ``hlc train`` collects them) and times, in CPU time of the
process and with wrappers that call the real functions, each part of the step:

- the policy (``alg.act`` over the batch, per env);
- the low level: MuJoCo's physics (``mujoco.mj_step``); its controller (the kinematic
  backend's differential IK, ``KinematicLowLevel._ik_update``: Pinocchio, the task rows,
  the QP; the qp backend's wbc_qp tick, ``B1Z1WholeBodyController.step``); the kinematic
  backend's contact-free check that decides whether the physics may be skipped
  (``_skip_physics``); the rest of the backend's ``step``;
- the student's perception (``ObjectCloudSensor.observe``: depth rays and the object
  cloud), the rest of the observations, episode resets, and the rest of the env step
  (rewards, success and failure checks).

Cases: ``kinematic``, the teacher group from a fresh policy (the start of training) and
from the shipped policy (late in training, when the robot works at the table and the
physics runs); the student group and the default mix (25 % students) from the shipped
policy; ``qp`` with the QP every 4th 2 ms physics step and in the fast training setting
(5 ms physics, the QP every 2nd step), 8 envs and half the steps each, the teacher group
from the shipped policy.

Then the PPO update of one default ``hlc train`` iteration (32 envs x 24 steps, the
default mix, from the shipped policy): its CPU time per env-step of the rollout.

The last rows compare the totals with the per-core budget the issue-4 targets leave on
this 2-core machine: 2,500 env-steps/s over 2 cores is 0.8 ms per env-step of one core
for the rollout *and* the PPO update together (1,000 with perception: 2 ms; ``qp`` at
300: 6.7 ms).

Every case runs ``--rounds`` times (default 2), the cases in turn; the table gives the
means and each round's total. Usage:
``python benchmarks/bench_step_budget.py [--quick] [--rounds 2]``; writes
``benchmarks/results/step_budget.json`` and ``.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from pathlib import Path

import mujoco
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_train import SHIPPED, training_runner  # noqa: E402
from machine import load_average, machine_info  # noqa: E402

from hlc.algorithms import TeacherStudentConfig  # noqa: E402
from hlc.env import EnvConfig  # noqa: E402
from hlc.env.config import QP_FAST_TRAINING  # noqa: E402
from hlc.env.loco_manip_env import LocoManipEnv  # noqa: E402
from hlc.io import atomic_write_bytes, atomic_write_json  # noqa: E402
from hlc.lowlevel.kinematic import KinematicLowLevel  # noqa: E402
from hlc.lowlevel.qp import QPLowLevel  # noqa: E402
from hlc.perception.object_cloud import ObjectCloudSensor  # noqa: E402
from robots.b1z1.wbc import B1Z1WholeBodyController  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
#: (owner, attribute, timer name) of every timed function.
TIMED = (
    (LocoManipEnv, "step_arrays", "env step"),
    (LocoManipEnv, "_compute_observations", "observations"),
    (LocoManipEnv, "_reset_env", "resets"),
    (KinematicLowLevel, "step", "low level"),
    (QPLowLevel, "step", "low level"),
    (KinematicLowLevel, "_ik_update", "controller"),
    (B1Z1WholeBodyController, "step", "controller"),
    (KinematicLowLevel, "_skip_physics", "contact-free check"),
    (ObjectCloudSensor, "observe", "perception"),
    (mujoco, "mj_step", "physics"),
)
#: The table's rows: (label, how to form it from the timers' totals).
ROWS: tuple[tuple[str, Callable[[dict[str, float]], float]], ...] = (
    ("policy (alg.act)", lambda t: t["policy"]),
    ("low level: physics (mj_step)", lambda t: t["physics"]),
    ("low level: controller (differential IK; wbc_qp tick)", lambda t: t["controller"]),
    ("low level: contact-free check", lambda t: t["contact-free check"]),
    (
        "low level: the rest",
        lambda t: t["low level"] - t["physics"] - t["controller"] - t["contact-free check"],
    ),
    ("perception (student clouds)", lambda t: t["perception"]),
    ("observations: the rest", lambda t: t["observations"] - t["perception"]),
    ("episode resets", lambda t: t["resets"]),
    (
        "env: rewards, checks, the rest",
        lambda t: t["env step"] - t["low level"] - t["observations"] - t["resets"],
    ),
)


class Timers:
    """CPU-time totals [s] (this process's) and call counts of wrapped functions."""

    def __init__(self) -> None:
        self.total: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)

    def wrap(self, name: str, fn: Callable) -> Callable:
        """Return ``fn`` timed under ``name`` (its answer and exceptions unchanged)."""

        def timed(*args, **kwargs):
            t = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                self.total[name] += time.process_time() - t
                self.calls[name] += 1

        return timed

    @contextlib.contextmanager
    def installed(self) -> Iterator[None]:
        """Time every function of :data:`TIMED` inside the block; restore them after.

        An inherited method is wrapped on the class named and removed from it again after.
        """
        saved = [(owner, attr, vars(owner).get(attr)) for owner, attr, _ in TIMED]
        try:
            for owner, attr, name in TIMED:
                setattr(owner, attr, self.wrap(name, getattr(owner, attr)))
            yield
        finally:
            for owner, attr, own in reversed(saved):
                if own is None:
                    delattr(owner, attr)
                else:
                    setattr(owner, attr, own)


def measure(
    teacher_fraction: float,
    checkpoint: Path | None,
    steps: int,
    envs: int = 16,
    **env_overrides,
) -> dict:
    """Return per-env-step milliseconds by component over ``steps`` steps of ``envs`` envs.

    ``env_overrides`` are further :class:`EnvConfig` fields (e.g. ``backend="qp"``).
    """
    cfg = EnvConfig(
        num_envs=envs,
        workers=1,
        pool_size=min(9, envs),
        teacher_fraction=teacher_fraction,
        **env_overrides,
    )
    env = LocoManipEnv(cfg)
    runner = training_runner(env, checkpoint)
    timers = Timers()
    obs = env.get_observations()
    with torch.inference_mode():
        for _ in range(3):  # warm-up
            obs, *_ = env.step(runner.alg.act(obs))
        with timers.installed():
            t0 = time.process_time()
            for _ in range(steps):
                t = time.process_time()
                actions = runner.alg.act(obs)
                timers.total["policy"] += time.process_time() - t
                obs, *_ = env.step(actions)
            cpu = time.process_time() - t0
    n = envs * steps
    parts = {label: 1e3 * f(timers.total) / n for label, f in ROWS}
    return {
        "ms_per_env_step": parts,
        "total_ms": 1e3 * cpu / n,
        "env_steps_per_s_one_core": n / cpu,
        # kinematic: the share of the IK intervals that ran MuJoCo (1 for qp: it always runs)
        "physics_share_of_intervals": timers.calls["physics"] / max(timers.calls["controller"], 1),
        "envs": envs,
        "steps": steps,
    }


def measure_update(envs: int = 32, threads: int = 2) -> dict:
    """Return the PPO update's cost (PPO epochs and L_rec) per env-step of its rollout.

    One ``hlc train`` iteration of the default training config from the shipped policy:
    a rollout of ``num_steps_per_env`` steps of ``envs`` envs (the default mix, one
    process), then ``alg.update()`` on ``threads`` torch threads, as the runner gives it
    (the env workers idle meanwhile). CPU time counts every thread, so it is core-time.
    """
    env = LocoManipEnv(EnvConfig(num_envs=envs, workers=1, pool_size=9))
    algo = TeacherStudentConfig()
    alg, obs = training_runner(env, SHIPPED).alg, env.get_observations()
    with torch.inference_mode():
        for _ in range(algo.num_steps_per_env):
            obs, rewards, dones, extras = env.step(alg.act(obs))
            alg.process_env_step(obs, rewards, dones, extras)
        alg.compute_returns(obs)
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        c0, t0 = time.process_time(), time.perf_counter()
        alg.update()
        cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    finally:
        torch.set_num_threads(before)
    n = envs * algo.num_steps_per_env
    return {
        "envs": envs,
        "steps": algo.num_steps_per_env,
        "threads": threads,
        "cpu_ms_per_env_step": 1e3 * cpu / n,
        "wall_ms_per_env_step": 1e3 * wall / n,
    }


def _mean(values) -> float:
    values = list(values)
    return sum(values) / len(values)


def combine(case: str, rounds: list[dict]) -> dict:
    """Return the mean over ``rounds`` (results of :func:`measure`) and the totals' range."""
    total = _mean(r["total_ms"] for r in rounds)
    return {
        "case": case,
        "ms_per_env_step": {
            label: _mean(r["ms_per_env_step"][label] for r in rounds)
            for label in rounds[0]["ms_per_env_step"]
        },
        "total_ms": total,
        "total_ms_rounds": [r["total_ms"] for r in rounds],
        "env_steps_per_s_one_core": 1e3 / total,
        "physics_share_of_intervals": _mean(r["physics_share_of_intervals"] for r in rounds),
        "envs": rounds[0]["envs"],
        "steps": rounds[0]["steps"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer steps (noisier)")
    parser.add_argument("--rounds", type=int, default=2, help="runs of every case, in turn")
    args = parser.parse_args()
    if args.rounds < 1:
        parser.error(f"--rounds must be >= 1; got {args.rounds}")
    torch.set_num_threads(1)  # as each env worker of hlc train
    steps = 20 if args.quick else 60
    load_start = load_average()
    qp = {"backend": "qp", "qp_decimation": 4}
    qp_fast = {"backend": "qp", **QP_FAST_TRAINING}
    cases = (
        ("teacher group, fresh policy", 1.0, None, 16, steps, {}),
        ("teacher group, shipped policy", 1.0, SHIPPED, 16, steps, {}),
        ("student group, shipped policy", 0.0, SHIPPED, 16, steps, {}),
        ("default mix, shipped policy", EnvConfig().teacher_fraction, SHIPPED, 16, steps, {}),
        ("qp (QP every 4th step), teacher group, shipped policy", 1.0, SHIPPED, 8, steps // 2, qp),
        (
            "qp (5 ms physics, QP every 2nd step), teacher group, shipped policy",
            1.0,
            SHIPPED,
            8,
            steps // 2,
            qp_fast,
        ),
    )
    runs: dict[str, list[dict]] = {case[0]: [] for case in cases}
    for k in range(args.rounds):
        for name, fraction, checkpoint, envs, n, overrides in cases:
            r = measure(fraction, checkpoint, n, envs, **overrides)
            runs[name].append(r)
            print(f"round {k + 1}: {name:<32} {r['total_ms']:.2f} ms per env-step")
    results = [combine(case[0], runs[case[0]]) for case in cases]
    updates = [measure_update() for _ in range(args.rounds)]
    update = {
        **updates[0],
        "cpu_ms_per_env_step": _mean(u["cpu_ms_per_env_step"] for u in updates),
        "wall_ms_per_env_step": _mean(u["wall_ms_per_env_step"] for u in updates),
        "cpu_ms_rounds": [u["cpu_ms_per_env_step"] for u in updates],
    }
    print(
        f"PPO update: {update['cpu_ms_per_env_step']:.3f} ms of CPU"
        f" ({update['wall_ms_per_env_step']:.3f} wall) per env-step of its rollout"
    )
    for r in results:
        print(
            f"{r['case']:<32} {r['total_ms']:.2f} ms per env-step"
            f" ({r['env_steps_per_s_one_core']:.0f} env-steps/s on one core),"
            f" physics in {100 * r['physics_share_of_intervals']:.0f} % of the intervals"
        )
        for label, ms in r["ms_per_env_step"].items():
            print(f"    {label:<34} {ms:6.3f} ms")
    machine = machine_info(load_start, torch=torch.__version__, mujoco=mujoco.__version__)
    command = "python benchmarks/bench_step_budget.py" + (" --quick" if args.quick else "")
    if args.rounds != 2:
        command += f" --rounds {args.rounds}"
    budget = {
        "kinematic teacher (2,500/s)": 2 * 1e3 / 2500,
        "with perception (1,000/s)": 2 * 1e3 / 1000,
        "qp (300/s)": 2 * 1e3 / 300,
    }
    doc = {
        "command": command,
        "machine": machine,
        "rounds": args.rounds,
        "cases": results,
        "update": update,
        "budget_ms": budget,
    }
    RESULTS.mkdir(exist_ok=True)
    atomic_write_json(RESULTS / "step_budget.json", doc)
    atomic_write_bytes(RESULTS / "step_budget.md", markdown(doc).encode())


def markdown(doc: dict) -> str:
    """Return the results document ``doc`` as a markdown table (components x cases)."""
    cases, machine = doc["cases"], doc["machine"]
    load = ", ".join(f"{x:.1f}" for x in machine["load_avg_start"])
    md = [
        "# Where an env step's time goes (one core)",
        "",
        f"`{doc['command']}` on {machine['platform']}, {machine['cpus']} CPUs, load"
        f" (1, 5, 15 min) ({load}) at the start, MuJoCo {machine['mujoco']}. One process,"
        " one torch thread, the training policy's sampled actions;"
        f" {doc['rounds']} rounds of the cases in turn (the mean; each round's total in the"
        " last row). Milliseconds of this process's CPU time per env-step (less sensitive"
        " to other load than wall time).",
        "",
        "| component | " + " | ".join(c["case"] for c in cases) + " |",
        "|---|" + "---|" * len(cases),
        "| envs x steps | " + " | ".join(f"{c['envs']} x {c['steps']}" for c in cases) + " |",
    ]
    for label in cases[0]["ms_per_env_step"]:
        md.append(
            f"| {label} | " + " | ".join(f"{c['ms_per_env_step'][label]:.3f}" for c in cases) + " |"
        )
    md += [
        "| **total** | " + " | ".join(f"**{c['total_ms']:.3f}**" for c in cases) + " |",
        "| env-steps/s on one core | "
        + " | ".join(f"{c['env_steps_per_s_one_core']:.0f}" for c in cases)
        + " |",
        "| physics ran in (share of the controller's intervals) | "
        + " | ".join(f"{100 * c['physics_share_of_intervals']:.0f} %" for c in cases)
        + " |",
        "| total in each round | "
        + " | ".join(" / ".join(f"{x:.3f}" for x in c["total_ms_rounds"]) for c in cases)
        + " |",
        "",
        "The PPO update (PPO epochs and L_rec) of one default iteration from the shipped"
        f" policy ({doc['update']['envs']} envs x {doc['update']['steps']} steps, default"
        f" mix, {doc['update']['threads']} torch threads as `hlc train` gives it):"
        f" **{doc['update']['cpu_ms_per_env_step']:.3f} ms** of CPU time (all threads) and"
        f" {doc['update']['wall_ms_per_env_step']:.3f} ms of wall time per env-step of its"
        " rollout (rounds: "
        + " / ".join(f"{x:.3f}" for x in doc["update"]["cpu_ms_rounds"])
        + ").",
        "",
        "Per-core budget the issue-4 targets leave on 2 cores, for the rollout and the PPO"
        " update together: "
        + "; ".join(f"{k}: {v:.1f} ms per env-step" for k, v in doc["budget_ms"].items())
        + ".",
    ]
    return "\n".join(md) + "\n"


if __name__ == "__main__":
    main()

"""High-level training throughput: env-steps/s of rollouts and of whole PPO iterations.

Rows (each measured in this one run, side by side):
- rollout only (the training policy's sampled actions + env step), per backend and group
  mix: ``kinematic`` teacher group only, the default mix (25 % students with
  perception), students only, each with a freshly initialized policy (the start of
  training: its random actions toggle the gripper and wander); the teacher group and the
  default mix with the shipped trained policy (late in training: the robot then works at
  the table, where the kinematic low level cannot skip the physics); ``qp`` teacher
  group, with the QP every 2 ms physics step (the reference), every 4th
  (``--env.qp-decimation 4``) and 5 ms physics with the QP every 2nd step
  (``--env.qp-physics-dt 0.005 --env.qp-decimation 2``, the fast training setting);
- end to end (rollout + PPO update + L_rec, ``hlc train``'s loop) with the default
  training config: ``kinematic``, the default mix and the teacher group alone from a
  fresh policy, and the default mix from the shipped policy (late in training); ``qp``,
  the teacher group with the QP every 4th 2 ms step and in the fast setting; with the
  share of the wall time spent in the update.

With more than one worker the parent's policy runs on one torch thread while the workers
step, as in ``hlc train``.

Usage: ``python benchmarks/bench_train.py [--quick]``; writes
``benchmarks/results/train_throughput.json`` and ``.md``. Targets (issue 4): kinematic
>= 2,500 env-steps/s for the teacher group, >= 1,000 with the student's perception, qp
>= 300.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import load_average, machine_info  # noqa: E402

from hlc.algorithms import TeacherStudentConfig, make_train_cfg  # noqa: E402
from hlc.env import EnvConfig  # noqa: E402
from hlc.env.config import QP_FAST_TRAINING  # noqa: E402
from hlc.io import atomic_write_bytes, atomic_write_json  # noqa: E402
from hlc.training.runner import HlcRunner  # noqa: E402
from hlc.training.train import init_from, make_env  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
SHIPPED = Path(__file__).resolve().parents[1] / "hlc" / "assets" / "policy" / "latest.pt"


def _cpu_time(env) -> float:
    """CPU time in [s] of this process and the env's worker processes (if any)."""
    workers = env.worker_cpu_time() if hasattr(env, "worker_cpu_time") else 0.0
    return time.process_time() + workers


def training_runner(env, checkpoint: Path | None) -> HlcRunner:
    """Return a training runner on ``env``: a fresh policy, or ``checkpoint``'s."""
    torch.manual_seed(0)
    runner = HlcRunner(env, make_train_cfg(TeacherStudentConfig()), None, progress=False)
    if checkpoint is not None:
        init_from(runner, checkpoint)
    return runner


#: Envs of the qp rows: 8 per worker, enough that the PPO update's fixed costs per
#: iteration (its mini-batches' Python and torch overheads) do not dominate it.
QP_ENVS = 16
QP_FAST_LABEL = "5 ms physics, QP every 2nd step (100 Hz)"


def _rollout(env_cfg: EnvConfig, steps: int, checkpoint: Path | None = None) -> tuple[float, float]:
    """Return env-steps per second of wall time and per second of CPU time (all processes).

    Actions are the training policy's samples (``alg.act``, as ``hlc train`` collects
    them): a freshly initialized policy (the start of training) or, with ``checkpoint``,
    a trained one (late in training).
    """
    env = make_env(env_cfg)
    runner = training_runner(env, checkpoint)
    obs = env.get_observations()
    threads = torch.get_num_threads()
    if env_cfg.workers > 1:
        # as HlcRunner.learn does while the workers step: the policy on one thread (more
        # only spin against the workers; the qp rows ran at half speed with two)
        torch.set_num_threads(1)
    try:
        with torch.inference_mode():
            for _ in range(3):  # warm-up
                obs, *_ = env.step(runner.alg.act(obs))
            c0, t0 = _cpu_time(env), time.perf_counter()
            for _ in range(steps):
                obs, *_ = env.step(runner.alg.act(obs))
            dt, cpu = time.perf_counter() - t0, _cpu_time(env) - c0
    finally:
        torch.set_num_threads(threads)
    if hasattr(env, "close"):
        env.close()
    return env_cfg.num_envs * steps / dt, env_cfg.num_envs * steps / cpu


def _train(
    env_cfg: EnvConfig, iterations: int, checkpoint: Path | None = None
) -> tuple[float, float, float, float]:
    """Return env-steps/s (wall, CPU), the wall time and the share of it in the PPO update."""
    env = make_env(env_cfg)
    algo = TeacherStudentConfig()
    runner = training_runner(env, checkpoint)
    with torch.inference_mode():  # warm-up, untimed: the workers' first steps load caches
        zero = torch.zeros(env_cfg.num_envs, env.num_actions)
        for _ in range(3):
            env.step(zero)
    update, in_update = runner.alg.update, [0.0]

    def timed_update(*args, **kwargs):
        t = time.perf_counter()
        try:
            return update(*args, **kwargs)
        finally:
            in_update[0] += time.perf_counter() - t

    runner.alg.update = timed_update
    c0, t0 = _cpu_time(env), time.perf_counter()
    runner.learn(iterations)
    dt, cpu = time.perf_counter() - t0, _cpu_time(env) - c0
    if hasattr(env, "close"):
        env.close()
    steps = iterations * algo.num_steps_per_env * env_cfg.num_envs
    return steps / dt, steps / cpu, dt, in_update[0] / dt


def _load(avg: tuple[float, ...]) -> str:
    return "(" + ", ".join(f"{x:.1f}" for x in avg) + ")"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer steps (noisier)")
    parser.add_argument("--workers", type=int, default=2, help="env processes")
    args = parser.parse_args()
    steps = 24 if args.quick else 48
    w = args.workers
    base = EnvConfig(num_envs=32, workers=w, pool_size=18)
    load_start = load_average()
    rows = []
    teachers = dataclasses.replace(base, teacher_fraction=1.0)
    # qp: the teacher group (the privileged policy trains there first), QP_ENVS envs
    qp1 = dataclasses.replace(
        teachers, backend="qp", num_envs=QP_ENVS, workers=min(w, QP_ENVS), pool_size=QP_ENVS
    )
    qp4 = dataclasses.replace(qp1, qp_decimation=4)
    qp_fast = dataclasses.replace(qp1, **QP_FAST_TRAINING)
    for name, cfg, n, checkpoint in (
        ("kinematic, teacher group only", teachers, steps, None),
        ("kinematic, default mix (25 % students)", base, steps, None),
        (
            "kinematic, student group only",
            dataclasses.replace(base, teacher_fraction=0.0),
            steps,
            None,
        ),
        ("kinematic, teacher group only, shipped policy", teachers, 3 * steps, SHIPPED),
        ("kinematic, default mix, shipped policy", base, 3 * steps, SHIPPED),
        ("qp, teacher group only", qp1, max(2, steps // 6), None),
        ("qp, teacher group only, QP every 4th physics step", qp4, max(4, steps // 3), None),
        (f"qp, teacher group only, {QP_FAST_LABEL}", qp_fast, max(4, steps // 3), None),
    ):
        sps, cps = _rollout(cfg, n, checkpoint)
        rows.append(
            {
                "row": f"rollout: {name}",
                "env_steps_per_s": sps,
                "env_steps_per_cpu_s": cps,
                "num_envs": cfg.num_envs,
            }
        )
        print(f"{rows[-1]['row']:<52} {sps:8.0f} env-steps/s {cps:8.0f} per CPU-s")
    its = 3 if args.quick else 6
    for name, cfg, checkpoint in (
        ("kinematic, default mix", base, None),
        ("kinematic, teacher group only", teachers, None),
        ("kinematic, default mix, from the shipped policy", base, SHIPPED),
        ("qp, teacher group only, QP every 4th physics step", qp4, None),
        (f"qp, teacher group only, {QP_FAST_LABEL}", qp_fast, None),
    ):
        sps, cps, dt, share = _train(cfg, its, checkpoint)
        rows.append(
            {
                "row": f"end to end: {name}, PPO + L_rec",
                "env_steps_per_s": sps,
                "env_steps_per_cpu_s": cps,
                "num_envs": cfg.num_envs,
                "seconds": dt,
                "update_share": share,
            }
        )
        print(
            f"{rows[-1]['row']:<52} {sps:8.0f} env-steps/s {cps:8.0f} per CPU-s,"
            f" {100 * share:.0f} % of the time in the update"
        )
    machine = machine_info(load_start, torch=torch.__version__)
    command = "python benchmarks/bench_train.py" + (" --quick" if args.quick else "")
    doc = {
        "command": command,
        "machine": machine,
        "workers": w,
        "rows": rows,
        "targets": {"kinematic teacher": 2500, "kinematic with perception": 1000, "qp": 300},
    }
    RESULTS.mkdir(exist_ok=True)
    atomic_write_json(RESULTS / "train_throughput.json", doc)
    md = [
        "# High-level training throughput",
        "",
        f"`{command}` on {machine['platform']}, {machine['cpus']} CPUs, load (1, 5, 15 min)"
        f" {_load(machine['load_avg_start'])} at the start and {_load(machine['load_avg'])} at"
        f" the end, {w} env worker processes. Per CPU-s: env-steps per second of CPU time"
        " of all the processes (the parent and the workers), less sensitive than wall time"
        " to other load on the machine. Time in the PPO update: the share of an end-to-end"
        " run's wall time in ``alg.update`` (PPO epochs and L_rec; the env workers idle).",
        "",
        "| measurement | envs | env-steps/s | env-steps per CPU-s | time in the PPO update |",
        "|---|---|---|---|---|",
    ]
    md += [
        f"| {r['row']} | {r['num_envs']} | {r['env_steps_per_s']:.0f} |"
        f" {r['env_steps_per_cpu_s']:.0f} |"
        + (f" {100 * r['update_share']:.0f} % |" if "update_share" in r else " - |")
        for r in rows
    ]
    md += ["", "Targets: kinematic >= 2,500 (teacher group), >= 1,000 with perception; qp >= 300."]
    atomic_write_bytes(RESULTS / "train_throughput.md", ("\n".join(md) + "\n").encode())


if __name__ == "__main__":
    main()

"""Simulation speed of the B1 + Z1 default scene: one ``mj_step``, and N sims at once.

Measures, with the robot standing under joint PD (``robots.b1z1.build_scene()``):

- the median time of one ``mj_step`` on one MjData;
- throughput in steps/s (mj_step calls of all simulations per wall-clock second, PD
  included) of N simulations: a Python loop over N MjData, a bare
  ``mujoco.batch.Batch``, and :class:`robots.batch.SceneBatch` (nominal and randomized
  parameters), with ``nstep`` 1 and 4 (the PD held over the substeps), plus a bare Batch
  of the robot alone on a plane for reference.

The development machine is shared: other processes' CPU load is measured during every
sample (from ``/proc/stat``), and only *clean* samples (others below ``clean_load``) count.
The cases are measured in interleaved rounds until each has ``repeats`` clean samples or
``max_time`` has passed; the table gives the median and the best of the clean samples (of
all samples, marked "contended", for a case that got none).
Results go to ``<out_dir>/sim.json`` and ``<out_dir>/sim.md``, written atomically.

Run: ``python benchmarks/bench_sim.py`` (``--help`` for the options).
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import os
import platform
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import tyro
from mujoco.batch import Batch

from robots import conventions as cv
from robots.b1z1 import build_scene, robot_spec
from robots.b1z1 import constants as c
from robots.batch import SceneBatch, actuator_joint_addresses

#: Throughput the issue asks of the batch on the 2-core development machine, in steps/s.
TARGET_STEPS_PER_S = 90_000


@dataclass(frozen=True)
class BenchConfig:
    """Options of the simulation benchmark."""

    nsim: int = 64
    """Number of simulations in the throughput cases."""
    nthread: int = 2
    """Threads of the batched cases."""
    single_steps: int = 3000
    """Timed ``mj_step`` calls for the single-step median (>= 2000)."""
    warmup_steps: int = 250
    """Steps before any timing, so that the robot has settled on its feet."""
    duration: float = 1.0
    """Wall-clock seconds per throughput sample."""
    repeats: int = 3
    """Clean samples wanted per throughput case."""
    clean_load: float = 0.1
    """A sample is clean if other processes used less than this share of the CPUs."""
    max_time: float = 600.0
    """Seconds after which the rounds stop, clean samples or not."""
    out_dir: Path = Path("benchmarks/results")
    """Where ``sim.json`` and ``sim.md`` go."""
    idle_wait: float = 0.0
    """Wait up to this many seconds for other processes to leave the CPUs (< 10 % load)."""


def pd_gains(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """Return joint PD gains (kp, kd) per actuator: legs stiff, arm softer, gripper soft."""
    gains = {**{j: (500.0, 10.0) for j in c.LEG_JOINTS}, **{j: (100.0, 2.0) for j in c.ARM_JOINTS}}
    gains[c.GRIPPER_JOINT] = (20.0, 0.5)
    kp_kd = np.array([gains[model.actuator(i).name] for i in range(model.nu)])
    return kp_kd[:, 0], kp_kd[:, 1]


class Controller:
    """Joint PD toward the ``stand`` keyframe, for (n, nq) or (nq,) states."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.qadr, self.vadr = actuator_joint_addresses(model)
        self.kp, self.kd = pd_gains(model)
        self.target = model.key_qpos[model.key(c.STAND_KEY).id][self.qadr]

    def __call__(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """Return the PD torques for joint state ``(qpos, qvel)``."""
        return self.kp * (self.target - qpos[..., self.qadr]) - self.kd * qvel[..., self.vadr]


def single_step_us(model: mujoco.MjModel, cfg: BenchConfig) -> dict:
    """Time single ``mj_step`` calls (PD computed outside the timed region)."""
    pd = Controller(model)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(c.STAND_KEY).id)
    mujoco.mj_forward(model, data)
    times = np.empty(cfg.single_steps)
    for i in range(cfg.warmup_steps + cfg.single_steps):
        data.ctrl[:] = pd(data.qpos, data.qvel)
        t0 = time.perf_counter_ns()
        mujoco.mj_step(model, data)
        if i >= cfg.warmup_steps:
            times[i - cfg.warmup_steps] = time.perf_counter_ns() - t0
    if data.qpos[2] < 0.45:
        raise RuntimeError(f"the robot fell during the single-step timing (z={data.qpos[2]:.3f})")
    us = times / 1e3
    return {
        "median_us": float(np.median(us)),
        "p10_us": float(np.percentile(us, 10)),
        "p90_us": float(np.percentile(us, 90)),
        "steps": cfg.single_steps,
    }


class OtherLoad:
    """Fraction of the machine's CPUs busy with *other* processes over a time span.

    Other processes on a small machine (tests, benchmarks) halve a 2-thread batch's
    throughput; recording their load tells a clean run from a contaminated one.
    """

    def __enter__(self) -> OtherLoad:
        self._t, self._own, self._busy = time.perf_counter(), time.process_time(), _busy_s()
        return self

    def __exit__(self, *exc) -> None:
        wall = time.perf_counter() - self._t
        own = time.process_time() - self._own
        other = _busy_s() - self._busy - own
        self.fraction = max(0.0, other) / ((os.cpu_count() or 1) * wall)


def _busy_s() -> float:
    """Seconds of CPU time all processes have used (from /proc/stat; 0 if unreadable)."""
    try:
        with open("/proc/stat") as f:
            ticks = [int(x) for x in f.readline().split()[1:]]
    except OSError:
        return 0.0
    idle = ticks[3] + ticks[4]  # idle + iowait
    return (sum(ticks[:8]) - idle) / os.sysconf("SC_CLK_TCK")


def wait_for_idle(timeout: float, threshold: float = 0.1) -> float:
    """Sleep until other processes use < ``threshold`` of the CPUs (1 s windows).

    Returns the load of the last window (the run goes on after ``timeout`` regardless).
    """
    deadline = time.perf_counter() + timeout
    while True:
        with OtherLoad() as load:
            time.sleep(1.0)
        if load.fraction < threshold or time.perf_counter() > deadline:
            return load.fraction


def _throughput(
    advance: Callable[[], None], steps_per_call: int, cfg: BenchConfig
) -> tuple[float, float]:
    """Return steps/s of ``advance`` over ``duration``, and the others' load meanwhile.

    ``advance`` runs ``steps_per_call`` mj_steps in all (simulations times substeps).
    """
    calls, t0 = 0, time.perf_counter()
    with OtherLoad() as load:
        while (elapsed := time.perf_counter() - t0) < cfg.duration:
            advance()
            calls += 1
    return calls * steps_per_call / elapsed, load.fraction


def case_loop(model: mujoco.MjModel, cfg: BenchConfig, nstep: int):
    """Return (advance, base heights) of a Python loop over nsim MjData."""
    pd, key = Controller(model), model.key(c.STAND_KEY).id
    datas = [mujoco.MjData(model) for _ in range(cfg.nsim)]
    for d in datas:
        mujoco.mj_resetDataKeyframe(model, d, key)

    def advance() -> None:
        for d in datas:
            d.ctrl[:] = pd(d.qpos, d.qvel)
            mujoco.mj_step(model, d, nstep)

    return advance, lambda: np.array([d.qpos[2] for d in datas])


def case_batch(model: mujoco.MjModel, cfg: BenchConfig, nstep: int):
    """Return (advance, base heights) of a bare ``mujoco.batch.Batch``, bound arrays."""
    pd = Controller(model)
    batch = Batch(model, cfg.nsim, cfg.nthread)
    batch.reset(keyframe=model.key(c.STAND_KEY).id)
    qpos, qvel, ctrl = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl")

    def advance() -> None:
        ctrl[:] = pd(qpos, qvel)
        batch.step(nstep=nstep)

    return advance, lambda: qpos[:, 2].copy()


def case_scene_batch(scene, cfg: BenchConfig, nstep: int, randomized: bool = False):
    """Return (advance, base heights) of a :class:`SceneBatch` (public API, copies)."""
    pd = Controller(scene.model)
    batch = SceneBatch(scene, cfg.nsim, cfg.nthread)
    if randomized:
        batch.randomize(0)
        batch.reset()

    def advance() -> None:
        batch.step(pd(batch.qpos, batch.qvel), nstep)

    return advance, lambda: batch.qpos[:, 2]


def robot_on_plane() -> mujoco.MjModel:
    """Return the robot alone on a plane, with the scene's stand keyframe (reference)."""
    scene = build_scene()
    spec = robot_spec()
    spec.worldbody.add_geom(
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0, 0, 0.05],
        contype=cv.WORLD_CONTYPE,
        conaffinity=cv.WORLD_CONAFFINITY,
    )
    robot_nq = spec.compile().nq
    spec.add_key(name=c.STAND_KEY, qpos=scene.model.key_qpos[0][:robot_nq].tolist())
    return spec.compile()


def machine() -> dict:
    """Describe the machine and software versions."""
    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if "model name" in line)
    except (OSError, StopIteration):
        pass
    return {
        "platform": platform.platform(),
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
    }


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=path.parent, delete=False, suffix=".tmp") as f:
        f.write(text)
        tmp = f.name
    os.chmod(tmp, 0o644)  # NamedTemporaryFile makes it private
    os.replace(tmp, path)


def markdown(result: dict) -> str:
    """Render the results as a markdown report."""
    cfg, m, s = result["config"], result["machine"], result["single_step"]
    lines = [
        "# Simulation benchmark: B1 + Z1 default scene",
        "",
        f"- command: `{result['command']}`",
        f"- date: {result['date']}",
        f"- machine: {m['cpu']}, {m['cpu_count']} CPUs, {m['platform']}",
        f"- python {m['python']}, mujoco {m['mujoco']}, numpy {m['numpy']}",
        f"- scene: {result['scene']}",
        "",
        f"Single `mj_step` (robot standing under PD, {s['steps']} steps): median "
        f"**{s['median_us']:.1f} us** (p10 {s['p10_us']:.1f}, p90 {s['p90_us']:.1f}; other "
        f"processes' load meanwhile {s['other_load']:.0%}).",
        "",
        f"Throughput, N = {cfg['nsim']} simulations, {cfg['nthread']} threads for the "
        f"batches; {cfg['duration']} s samples, clean if other processes used < "
        f"{cfg['clean_load']:.0%} of the CPUs:",
        "",
        "| case | nstep | steps/s (median) | steps/s (best) | vs. loop | clean samples |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    loop = result["throughput"][0]["median"]
    for row in result["throughput"]:
        lines.append(
            f"| {row['case']} | {row['nstep']} | {row['median']:,.0f} | {row['best']:,.0f} | "
            f"{row['median'] / loop:.2f}x | {row['clean_samples']}/{len(row['samples'])}"
            f"{'' if row['clean_samples'] else ' (contended)'} |"
        )
    t = result["target"]
    lines += [
        "",
        f"Target {t['steps_per_s']:,} steps/s (SceneBatch, default scene): median "
        f"{t['achieved']:,.0f} steps/s - **{'met' if t['met'] else 'not met'}**.",
        "",
    ]
    return "\n".join(lines)


def main(cfg: BenchConfig) -> dict:
    """Run the benchmark, print the table and write the results."""
    if cfg.nsim < 1 or cfg.nthread < 1 or cfg.repeats < 1 or cfg.duration <= 0:
        raise ValueError("nsim, nthread, repeats must be >= 1 and duration > 0")
    if not 0.0 < cfg.clean_load <= 1.0 or cfg.max_time <= 0:
        raise ValueError("clean_load must be in (0, 1] and max_time > 0")
    if cfg.single_steps < 2000:
        raise ValueError(f"single_steps must be >= 2000; got {cfg.single_steps}")
    scene = build_scene()
    model = scene.model
    if cfg.idle_wait > 0 and wait_for_idle(cfg.idle_wait) >= 0.1:
        print(f"warning: other processes still load the CPUs after {cfg.idle_wait} s")
    with OtherLoad() as load:
        single = single_step_us(model, cfg)
    single["other_load"] = round(load.fraction, 3)
    bare = robot_on_plane()
    cases = [
        ("Python loop over MjData", 1, lambda: case_loop(model, cfg, 1)),
        ("mujoco.batch.Batch", 1, lambda: case_batch(model, cfg, 1)),
        ("mujoco.batch.Batch", 4, lambda: case_batch(model, cfg, 4)),
        ("SceneBatch", 1, lambda: case_scene_batch(scene, cfg, 1)),
        ("SceneBatch", 4, lambda: case_scene_batch(scene, cfg, 4)),
        ("SceneBatch, randomized", 1, lambda: case_scene_batch(scene, cfg, 1, True)),
        ("mujoco.batch.Batch, robot + plane only", 1, lambda: case_batch(bare, cfg, 1)),
    ]
    built = []
    for name, nstep, make in cases:
        advance, height = make()
        for _ in range(-(-cfg.warmup_steps // nstep)):
            advance()
        built.append((name, nstep, advance, height))
    samples = {i: [] for i in range(len(built))}
    loads = {i: [] for i in range(len(built))}
    t_end = time.perf_counter() + cfg.max_time

    def clean(i: int) -> list[float]:
        return [x for x, load in zip(samples[i], loads[i], strict=True) if load < cfg.clean_load]

    while time.perf_counter() < t_end and any(len(clean(i)) < cfg.repeats for i in samples):
        for i, (_, nstep, advance, _) in enumerate(built):
            rate, load = _throughput(advance, cfg.nsim * nstep, cfg)
            samples[i].append(rate)
            loads[i].append(load)
    throughput = []
    for i, (name, nstep, _, height) in enumerate(built):
        if np.min(height()) < 0.45:
            raise RuntimeError(f"{name}: a robot fell during the measurement")
        used = clean(i) or samples[i]
        throughput.append(
            {
                "case": name,
                "nstep": nstep,
                "median": float(np.median(used)),
                "best": float(np.max(used)),
                "clean_samples": len(clean(i)),
                "samples": [float(x) for x in samples[i]],
                "other_load": [round(x, 3) for x in loads[i]],
            }
        )
    achieved = max(r["median"] for r in throughput if r["case"] == "SceneBatch")
    result = {
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": machine(),
        "config": {
            k: str(v) if isinstance(v, Path) else v for k, v in dataclasses.asdict(cfg).items()
        },
        "scene": "robots.b1z1.build_scene() (plane, table 0.3 m, cuboidal object, seed 0), "
        f"nq={model.nq}, nv={model.nv}, nu={model.nu}, timestep={model.opt.timestep} s",
        "single_step": single,
        "throughput": throughput,
        "target": {
            "steps_per_s": TARGET_STEPS_PER_S,
            "achieved": achieved,
            "met": achieved >= TARGET_STEPS_PER_S,
        },
    }
    report = markdown(result)
    print(report)
    _write_atomic(cfg.out_dir / "sim.json", json.dumps(result, indent=2) + "\n")
    _write_atomic(cfg.out_dir / "sim.md", report)
    return result


if __name__ == "__main__":
    main(tyro.cli(BenchConfig))

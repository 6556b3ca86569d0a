"""Cost and tracking accuracy of the low-level backends: ``python -m hlc.lowlevel.benchmark``.

For each backend (and setting), on a plane with no table (seeded, deterministic):

- CPU time (``time.process_time``, so other processes on the machine do not count) of
  one 0.1 s step, median over ``--steps`` steps of random small EE deltas, standing and
  walking at 0.4 m/s;
- EE error [mm] after a 2 cm forward + 2 cm up delta, 0.1 s and 0.5 s after it;
- base distance error [mm] after 1 s at 0.4 m/s.

Example: ``python -m hlc.lowlevel.benchmark kinematic --set ik_dt=0.1 --set ik_correction=1``.
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from hlc.lowlevel.base import LowLevelCommand
from hlc.lowlevel.registry import LOWLEVELS, make_lowlevel


def measure(name: str, steps: int = 30, seed: int = 0, **cfg) -> dict[str, float]:
    """Return the cost [ms] and accuracy [mm] figures of backend ``name``."""
    ll = make_lowlevel(name, **cfg)
    scene = ll.build_scene("plane", 0.0, None, seed)
    ll.bind(scene)
    data = mujoco.MjData(scene.model)
    rng = np.random.default_rng(seed)
    scale = np.array([0.01, 0.01, 0.01, 0.03, 0.03, 0.03])
    out: dict[str, float] = {}
    ll.reset(data, (0.0, 0.0, 0.0))
    for label, v_x in (("stand", 0.0), ("walk", 0.4)):
        times = []
        for _ in range(steps):
            cmd = LowLevelCommand(rng.uniform(-1, 1, 6) * scale, v_x=v_x)
            t = time.process_time()
            ll.step(data, cmd, 0.1)
            times.append(time.process_time() - t)
        out[f"{label} ms/step"] = 1e3 * float(np.median(times))
    ll.reset(data, (0.0, 0.0, 0.0))
    ll.step(data, LowLevelCommand(), 0.2)
    e0, _ = ll.ee_pose(data)
    goal = e0 + [0.02, 0.0, 0.02]
    ll.step(data, LowLevelCommand(np.array([0.02, 0.0, 0.02, 0.0, 0.0, 0.0])), 0.1)
    out["delta err 0.1 s mm"] = 1e3 * float(np.linalg.norm(ll.ee_pose(data)[0] - goal))
    ll.step(data, LowLevelCommand(), 0.4)
    out["delta err 0.5 s mm"] = 1e3 * float(np.linalg.norm(ll.ee_pose(data)[0] - goal))
    ll.reset(data, (0.0, 0.0, 0.0))
    for _ in range(10):
        ll.step(data, LowLevelCommand(v_x=0.4), 0.1)
    out["walk 1 s err mm"] = 1e3 * float(ll.base_pose(data)[0][0] - 0.4)
    return out


def _value(text: str) -> object:
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def main(argv: list[str] | None = None) -> None:
    """Print :func:`measure` for the backends named on the command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("backends", nargs="*", default=sorted(LOWLEVELS))
    parser.add_argument("--steps", type=int, default=30, help="timed steps per phase")
    parser.add_argument("--set", action="append", default=[], help="backend setting k=v")
    args = parser.parse_args(argv)
    cfg = {}
    for item in args.set:
        key, _, value = item.partition("=")
        cfg[key] = _value(value)
    for name in args.backends:
        result = measure(name, args.steps, **cfg)
        print(name, cfg, {k: round(v, 2) for k, v in result.items()})


if __name__ == "__main__":
    main()

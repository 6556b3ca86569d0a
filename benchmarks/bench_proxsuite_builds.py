"""ProxSuite's baseline build vs its vectorized (AVX-512/AVX2) one: reproducibility and cost.

For each build, in a fresh process: 20 fresh B1+Z1 controllers (``robots.b1z1.wbc``, a
walking command) each solve their first tick's QP from the same state; the row counts the
runs whose solution differs from the first run's in any bit (the QPs themselves are
bit-identical). Then the QPs of 1,000 walking ticks are re-solved by one persistent
``ProxQPSolver`` (the mean time per solve of the best of 3 passes). ``wbc_qp`` loads the
baseline build unless ``WBC_QP_PROXSUITE_SIMD=1`` (``wbc_qp/solvers/_proxsuite.py``).

Usage: ``python benchmarks/bench_proxsuite_builds.py``; writes
``benchmarks/results/proxsuite_builds.json`` and ``.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

RESULTS = Path(__file__).resolve().parent / "results"
RUNS = 20
TICKS = 1000


def _worker() -> dict:
    import copy
    import time

    import mujoco
    import numpy as np

    from hlc.lowlevel import make_lowlevel
    from wbc_qp.solvers._proxsuite import BUILD, DETERMINISTIC
    from wbc_qp.solvers.proxqp_solver import ProxQPSolver

    ll = make_lowlevel("qp")
    scene = ll.build_scene("plane", 0.3, "cuboidal", 0)
    ll.bind(scene)
    model = scene.model

    def first_solution() -> np.ndarray:
        data = mujoco.MjData(model)
        ll.reset(data, (0.0, 0.0, 0.0))
        ctl = ll.wbc.controller
        ctl.set_command(v_x=0.3, yaw_rate=0.2)
        solve, out = ctl.solver.solve, {}

        def spy(p):
            sol = solve(p)
            out.setdefault("x", sol.x.copy())
            return sol

        ctl.solver.solve = spy
        ll.wbc.step(data)
        return out["x"]

    xs = [first_solution() for _ in range(RUNS)]
    differ = sum(not np.array_equal(x, xs[0]) for x in xs[1:])
    spread = max(float(np.abs(x - xs[0]).max()) for x in xs)
    # QPs of a walk, re-solved warm by one solver
    data = mujoco.MjData(model)
    ll.reset(data, (0.0, 0.0, 0.0))
    ctl = ll.wbc.controller
    ctl.set_command(v_x=0.3, yaw_rate=0.2)
    problems, solve = [], ctl.solver.solve
    ctl._lane = False  # every QP through solver.solve (a lane solves in its own kernel)

    def record(p):
        problems.append(copy.deepcopy(p))
        return solve(p)

    ctl.solver.solve = record
    for _ in range(TICKS):
        ll.wbc.step(data)
        mujoco.mj_step(model, data)
    times = []
    for _ in range(3):
        s = ProxQPSolver()
        t0 = time.perf_counter()
        for p in problems:
            s.solve(p)
        times.append((time.perf_counter() - t0) / len(problems))
    return {
        "build": BUILD,
        "deterministic_flag": DETERMINISTIC,
        "runs": RUNS,
        "runs_differing": differ,
        "max_difference": spread,
        "solves": len(problems),
        "solve_us": 1e6 * min(times),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        print(json.dumps(_worker()))
        return
    from hlc.io import atomic_write_bytes, atomic_write_json

    rows = []
    settings = (("baseline (wbc_qp's default)", "0"), ("vectorized (ProxSuite's pick)", "1"))
    for label, simd in settings:
        env = {**os.environ, "WBC_QP_PROXSUITE_SIMD": simd}
        out = subprocess.run(
            [sys.executable, __file__, "--worker"], env=env, capture_output=True, text=True
        )
        if out.returncode != 0:
            raise SystemExit(f"worker failed ({label}):\n{out.stderr}")
        row = {"setting": label, **json.loads(out.stdout.strip().splitlines()[-1])}
        rows.append(row)
        print(row, flush=True)
    machine = {"platform": platform.platform(), "cpus": os.cpu_count(), "load": os.getloadavg()}
    command = "python benchmarks/bench_proxsuite_builds.py"
    atomic_write_json(
        RESULTS / "proxsuite_builds.json", {"command": command, "machine": machine, "rows": rows}
    )
    md = [
        "# ProxSuite builds: reproducibility and solve time",
        "",
        f"`{command}` on {machine['platform']}, {machine['cpus']} CPUs, load {machine['load']}."
        f" {RUNS} fresh controllers solve their first walking tick's QP from one state;"
        f" then {TICKS} ticks' QPs are re-solved warm by one solver.",
        "",
        "| setting | extension | runs differing from the first | largest difference |"
        " solve us (mean, best of 3) |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        md.append(
            f"| {r['setting']} | `{r['build']}` | {r['runs_differing']} of {r['runs'] - 1} |"
            f" {r['max_difference']:.1e} | {r['solve_us']:.1f} |"
        )
    atomic_write_bytes(RESULTS / "proxsuite_builds.md", ("\n".join(md) + "\n").encode())


if __name__ == "__main__":
    main()

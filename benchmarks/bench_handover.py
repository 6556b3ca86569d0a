"""qp+rl handovers: the largest per-step actuator force change, with and without blending.

For each command (walk, walk + turn, stand, back + turn) the ``qp+rl`` backend walks on
the plane, the QP is made to fail for 0.3 s (``inject_qp_failure``), the policy takes
over and hands back once it is safe. Each handover's largest force change between two
2 ms physics steps within ``FORCE_WINDOW`` is recorded (``handover_log``), for several
blend times (0 = switch at once). For scale, the same change is measured in steady QP
walking and steady policy walking (the QP failing throughout). Usage::

    python benchmarks/bench_handover.py

writes ``benchmarks/results/handover.json`` and ``.md``.
"""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hlc.io import atomic_write_bytes, atomic_write_json  # noqa: E402
from hlc.lowlevel import LowLevelCommand, make_lowlevel  # noqa: E402
from hlc.lowlevel.qp_rl import HANDOVER_FORCE_STEP  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
COMMANDS = ((0.3, 0.0), (0.4, 0.3), (0.0, 0.0), (-0.2, -0.4))
BLENDS = (0.1, 0.04, 0.0)


def _episode(blend: float, v: float, w: float, fail_at: int, fail_s: float) -> dict:
    ll = make_lowlevel("qp+rl", blend_time=blend)
    scene = ll.build_scene("plane", 0.0, None, 0)
    data = mujoco.MjData(scene.model)
    ll.bind(scene)
    ll.reset(data, (0.0, 0.0, 0.0))
    cmd = LowLevelCommand(v_x=v, yaw_rate=w)
    act = ll._act18
    prev, steady = None, 0.0
    for i in range(40):  # 4 s
        if i == fail_at:
            ll.inject_qp_failure(fail_s)
        for _ in range(50):
            ll.step(data, cmd, 0.002)
            f = data.actuator_force[act].copy()
            if prev is not None and i >= 5 and not ll.handover_log:
                steady = max(steady, float(np.abs(f - prev).max()))
            prev = f
    return {
        "handovers": [(h["to"], h["reason"], h["max_dforce"]) for h in ll.handover_log],
        "steady_before": steady,
        "fallen": ll.fallen(data),
    }


def main() -> None:
    rows = []
    for blend in BLENDS:
        for k, (v, w) in enumerate(COMMANDS):
            r = _episode(blend, v, w, 10 + k, 0.3)
            rows.append({"blend_s": blend, "v_x": v, "yaw_rate": w, **r})
            print(blend, v, w, [round(h[2]) for h in r["handovers"]], r["fallen"], flush=True)
    # steady policy walking for scale: the QP fails from the start for the whole run
    rl_steady = []
    for v, w in COMMANDS:
        ll = make_lowlevel("qp+rl")
        scene = ll.build_scene("plane", 0.0, None, 0)
        data = mujoco.MjData(scene.model)
        ll.bind(scene)
        ll.reset(data, (0.0, 0.0, 0.0))
        ll.inject_qp_failure(10.0)
        prev, worst = None, 0.0
        for i in range(30):
            for _ in range(50):
                ll.step(data, LowLevelCommand(v_x=v, yaw_rate=w), 0.002)
                f = data.actuator_force[ll._act18].copy()
                if prev is not None and i >= 5:
                    worst = max(worst, float(np.abs(f - prev).max()))
                prev = f
        rl_steady.append(worst)
    command = "python benchmarks/bench_handover.py"
    machine = {"platform": platform.platform(), "cpus": os.cpu_count()}
    doc = {
        "command": command,
        "machine": machine,
        "bound": HANDOVER_FORCE_STEP,
        "rows": rows,
        "rl_steady": rl_steady,
    }
    atomic_write_json(RESULTS / "handover.json", doc)
    md = [
        "# qp+rl handovers: largest per-step actuator force change [N m]",
        "",
        f"`{command}` on {machine['platform']}, {machine['cpus']} CPUs. Plane, 0.3 s "
        "injected QP failure per run; each cell lists the handovers (to RL, back to QP, "
        f"...). Documented bound: {HANDOVER_FORCE_STEP:.0f} N m.",
        "",
        "| blend [s] | command (v_x, yaw) | handovers: max force step | QP steady | fell |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        cells = ", ".join(f"{to} {d:.0f}" for to, _, d in r["handovers"])
        md.append(
            f"| {r['blend_s']} | ({r['v_x']}, {r['yaw_rate']}) | {cells} | "
            f"{r['steady_before']:.0f} | {r['fallen']} |"
        )
    md += [
        "",
        "Steady policy walking (QP failing throughout), same commands: "
        + ", ".join(f"{x:.0f}" for x in rl_steady)
        + " N m (its 50 Hz target updates with kp 300).",
    ]
    atomic_write_bytes(RESULTS / "handover.md", ("\n".join(md) + "\n").encode())


if __name__ == "__main__":
    main()

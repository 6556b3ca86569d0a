"""benchmarks/bench_step_budget.py: the per-component split of an env step adds up."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import mujoco
import pytest

ROOT = Path(__file__).resolve().parents[1]
_PATH = ROOT / "benchmarks" / "bench_step_budget.py"
_spec = importlib.util.spec_from_file_location("budget", _PATH)
budget = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(budget)


def test_timers_restore_what_they_wrap_and_keep_answers_and_errors():
    originals = [getattr(owner, attr) for owner, attr, _ in budget.TIMED]
    timers = budget.Timers()
    with pytest.raises(RuntimeError, match="inside"):
        with timers.installed():
            assert mujoco.mj_step is not originals[-1]
            model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
            data = mujoco.MjData(model)
            mujoco.mj_step(model, data, 3)  # the real step: time advances
            assert data.time == pytest.approx(3 * model.opt.timestep)
            raise RuntimeError("inside")
    assert [getattr(owner, attr) for owner, attr, _ in budget.TIMED] == originals
    assert timers.calls["physics"] == 1 and timers.total["physics"] > 0.0
    boom = timers.wrap("boom", lambda: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        boom()
    assert timers.calls["boom"] == 1


def test_components_add_up_to_the_step_and_the_table_lists_them():
    r = budget.measure(teacher_fraction=0.5, checkpoint=budget.SHIPPED, steps=3, envs=2)
    parts = r["ms_per_env_step"]
    assert set(parts) == {label for label, _ in budget.ROWS}
    assert all(ms >= 0.0 for ms in parts.values()), parts
    assert parts["low level: controller (differential IK; wbc_qp tick)"] > 0.0
    assert parts["perception (student clouds)"] > 0.0
    # the components are disjoint parts of the loop: they cover it, less the loop's own cost
    assert 0.8 * r["total_ms"] < sum(parts.values()) <= r["total_ms"]
    assert 0.0 <= r["physics_share_of_intervals"] <= 1.0
    doc = {
        "command": "c",
        "machine": {"platform": "p", "cpus": 2, "load_avg_start": (0, 0, 0), "mujoco": "m"},
        "rounds": 2,
        "cases": [budget.combine("a", [r, {**r, "total_ms": 3 * r["total_ms"]}])],
        "update": {
            "envs": 2,
            "steps": 3,
            "threads": 1,
            "cpu_ms_per_env_step": 0.25,
            "wall_ms_per_env_step": 0.5,
            "cpu_ms_rounds": [0.2, 0.3],
        },
        "budget_ms": {"x": 0.8},
    }
    md = budget.markdown(doc)
    assert (
        md.count("\n| ") == len(parts) + 6
    )  # header, sizes, components, total, rate, physics, rounds
    assert f"**{2 * r['total_ms']:.3f}**" in md and "x: 0.8 ms" in md
    assert f"{r['total_ms']:.3f} / {3 * r['total_ms']:.3f}" in md
    assert "**0.250 ms**" in md and "(rounds: 0.200 / 0.300)" in md


def test_the_qp_backend_splits_into_its_controller_and_physics():
    r = budget.measure(1.0, None, steps=1, envs=1, backend="qp", qp_decimation=4)
    parts = r["ms_per_env_step"]
    assert parts["low level: controller (differential IK; wbc_qp tick)"] > 0.0
    assert parts["low level: physics (mj_step)"] > 0.0
    assert parts["low level: contact-free check"] == 0.0 and r["physics_share_of_intervals"] == 1
    assert 0.8 * r["total_ms"] < sum(parts.values()) <= r["total_ms"]


def test_machine_info_records_the_start_load_and_the_versions_given():
    import machine  # benchmarks/machine.py, on the path once a benchmark is loaded

    info = machine.machine_info((1.0, 2.0, 3.0), mujoco=mujoco.__version__)
    assert info["load_avg_start"] == (1.0, 2.0, 3.0)
    assert info["mujoco"] == mujoco.__version__ and info["cpus"] >= 1
    assert len(info["load_avg"]) == 3 and info["platform"]


def test_the_update_is_timed_on_a_real_rollout():
    u = budget.measure_update(envs=2, threads=1)
    assert u["steps"] == budget.TeacherStudentConfig().num_steps_per_env and u["envs"] == 2
    assert u["cpu_ms_per_env_step"] > 0.0 and u["wall_ms_per_env_step"] > 0.0


def test_an_inherited_method_is_wrapped_on_the_subclass_and_removed_after(monkeypatch):
    class Base:
        def f(self) -> int:
            return 7

    class Child(Base):
        pass

    monkeypatch.setattr(budget, "TIMED", ((Child, "f", "f"),))
    timers = budget.Timers()
    with timers.installed():
        assert "f" in vars(Child) and Child().f() == 7
    assert "f" not in vars(Child) and Child.f is Base.f
    assert timers.calls["f"] == 1

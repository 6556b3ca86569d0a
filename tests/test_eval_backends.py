"""benchmarks/eval_backends.py: its rows read both scores from a report, its chart is a PNG."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import eval_backends  # noqa: E402

from hlc.evaluation import write_report  # noqa: E402


def _episodes(n_held: int, n_first: int, n: int = 10) -> list[dict]:
    return [
        {
            "tag": i,
            "outcome": "success" if i < n_held else ("dropped" if i < n_first else "timeout"),
            "success": i < n_held,
            "success_first_crossing": i < n_first,
            "lifted": False,
            "category": "spherical",
            "terrain": "plane",
            "table_height": 0.3,
            "start_distance": 0.1,
        }
        for i in range(n)
    ]


def test_rows_carry_both_scores_and_the_chart_is_written(tmp_path):
    header = {"title": "t", "command": "hlc eval", "wall_time_s": 1.0}
    rows = []
    for name, held, first in (("kinematic", 5, 9), ("qp", 2, 6)):
        doc = write_report(_episodes(held, first), tmp_path, header, name)
        rows.append(eval_backends._row(name, doc))
    assert [r["success"] for r in rows] == [0.5, 0.2]
    assert [r["success_first_crossing"] for r in rows] == [0.9, 0.6]
    assert rows[0]["outcomes"] == {"success": 5, "dropped": 4, "timeout": 1}
    eval_backends.plot_backends(rows, tmp_path / "b.png", "t")
    assert (tmp_path / "b.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_rows_name_the_qp_physics_step_and_older_qp_reports_read_as_2_ms(tmp_path):
    base = {"title": "t", "command": "hlc eval", "wall_time_s": 1.0}
    cases = (
        ({**base, "qp_decimation": 2, "qp_physics_dt": 0.005}, 0.005),
        ({**base, "qp_decimation": 4}, 0.002),  # a report from before the option
        (base, None),  # not a qp evaluation
    )
    for i, (header, physics_dt) in enumerate(cases):
        doc = write_report(_episodes(1, 1), tmp_path, header, f"r{i}")
        assert eval_backends._row("qp", doc)["qp_physics_dt"] == physics_dt


def test_a_physics_step_out_of_range_is_refused_before_any_evaluation(monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["eval_backends.py", "--qp-physics-dt", "0.01"])
    monkeypatch.setattr(eval_backends, "hlc", lambda argv: pytest.fail("an evaluation ran"))
    with pytest.raises(SystemExit) as exc:
        eval_backends.main()
    assert exc.value.code == 2 and "--qp-physics-dt" in capsys.readouterr().err

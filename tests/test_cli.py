import json

import pytest

from hlc.cli import main


def test_demo_writes_png_and_metrics(tmp_path, capsys):
    out = tmp_path / "demo"
    rc = main(["demo", "--seconds", "0.5", "--out", str(out), "--width", "64", "--height", "48"])
    assert rc == 0
    png = (out / "demo.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["fell"] is False
    assert metrics["sim_seconds"] == pytest.approx(0.5)
    assert "demo: 0.5 s simulated" in capsys.readouterr().out


def test_demo_rejects_bad_input_before_writing(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--table-height", "0.9", "--out", str(out)]) == 2
    assert "table_height must be in [0.0, 0.6]" in capsys.readouterr().err
    assert not out.exists()

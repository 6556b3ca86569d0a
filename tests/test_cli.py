import dataclasses
import json
from pathlib import Path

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


TINY_ENV = [
    "--env.num-envs",
    "2",
    "--env.workers",
    "1",
    "--env.pool-size",
    "2",
    "--env.teacher-fraction",
    "0.5",
    "--env.terrains",
    "plane",
    "--env.categories",
    "cuboidal",
    "spherical",
    "--env.episode-steps",
    "6",
]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    args = [
        "train",
        *TINY_ENV,
        "--iterations",
        "2",
        "--algo.num-steps-per-env",
        "4",
        "--log-root",
        str(root),
        "--run-name",
        "r",
        "--save-interval",
        "1",
        "--no-progress",
    ]
    assert main(args) == 0
    return root / "r"


def test_train_writes_config_checkpoints_and_logs(tiny_run):
    cfg = json.loads((tiny_run / "config.json").read_text())
    assert cfg["command"].startswith("hlc train")
    assert cfg["config"]["env"]["num_envs"] == 2
    assert (tiny_run / "latest.pt").is_file() and (tiny_run / "model_1.pt").is_file()
    assert list(tiny_run.glob("events.out.tfevents.*"))
    hist = json.loads((tiny_run / "history.json").read_text())
    assert [h["iteration"] for h in hist] == [0, 1]
    assert not list(tiny_run.glob(".*.tmp*"))  # atomic writes left no temp files


def test_a_config_saved_before_a_field_reads_back_as_it_ran(tiny_run, tmp_path):
    import shutil

    from hlc.env import RewardConfig
    from hlc.training.run_config import load_run_config

    fresh, _, _ = load_run_config(tiny_run / "latest.pt")
    assert fresh.rewards.body_contact == RewardConfig().body_contact > 0
    run = tmp_path / "old"
    shutil.copytree(tiny_run, run)
    record = json.loads((run / "config.json").read_text())
    del record["config"]["env"]["rewards"]["body_contact"]  # as runs saved before it
    (run / "config.json").write_text(json.dumps(record))
    old, _, _ = load_run_config(run / "latest.pt")
    assert old.rewards.body_contact == 0.0  # what such runs trained with
    w = fresh.rewards.body_contact
    assert dataclasses.replace(old.rewards, body_contact=w) == fresh.rewards
    root = Path(__file__).resolve().parents[1]
    shipped, _, _ = load_run_config(root / "hlc/assets/policy/latest.pt")
    assert shipped.rewards.body_contact == 0.0


def test_resume_continues_iterations(tiny_run, tmp_path):
    import shutil

    run = tmp_path / "r"
    shutil.copytree(tiny_run, run)
    assert main(["train", "--resume", str(run), "--iterations", "1", "--no-progress"]) == 0
    hist = json.loads((run / "history.json").read_text())
    assert [h["iteration"] for h in hist] == [0, 1, 2]
    # the step count and the training time go on from the run's, not from zero
    assert [h["steps"] for h in hist] == [8, 16, 24]  # 2 envs x 4 steps per iteration
    assert hist[2]["time_s"] > hist[1]["time_s"] > hist[0]["time_s"] > 0
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["config"]["env"]["num_envs"] == 2  # the run's own config, not the defaults
    assert len(cfg["resumed"]) == 1


def test_init_checkpoint_starts_a_new_run_from_the_weights(tiny_run, tmp_path, capsys):
    import torch

    from hlc.algorithms import make_train_cfg
    from hlc.training.run_config import load_run_config
    from hlc.training.runner import HlcRunner
    from hlc.training.train import init_from, make_env

    ckpt = tiny_run / "latest.pt"
    env_cfg, algo, _ = load_run_config(ckpt)
    runner = HlcRunner(make_env(env_cfg), make_train_cfg(algo), None, progress=False)
    init_from(runner, ckpt)
    saved = torch.load(ckpt, weights_only=False)["actor_state_dict"]
    mine = runner.alg._raw_actor.state_dict()
    assert all(torch.equal(mine[k], saved[k]) for k in saved)
    assert runner.current_learning_iteration == 0
    # a new run on another backend, from the kinematic-trained weights
    args = [*TINY_ENV, "--env.backend", "rl", "--algo.num-steps-per-env", "2"]
    args += ["--iterations", "1", "--log-root", str(tmp_path), "--run-name", "ft"]
    assert main(["train", *args, "--init-checkpoint", str(ckpt), "--no-progress"]) == 0
    hist = json.loads((tmp_path / "ft" / "history.json").read_text())
    assert [h["iteration"] for h in hist] == [0]
    cfg = json.loads((tmp_path / "ft" / "config.json").read_text())
    assert cfg["config"]["env"]["backend"] == "rl"
    assert cfg["config"]["init_checkpoint"] == str(ckpt)
    bad = ["train", "--init-checkpoint", str(ckpt), "--resume", str(tiny_run), "--no-progress"]
    assert main(bad) == 2
    assert "init_checkpoint" in capsys.readouterr().err


def test_eval_writes_tables(tiny_run, tmp_path, capsys):
    out = tmp_path / "ev"
    args = [
        "eval",
        "--checkpoint",
        str(tiny_run / "latest.pt"),
        "--num-envs",
        "2",
        "--protocol.episodes-per-category",
        "2",
        "--protocol.categories",
        "cuboidal",
        "spherical",
        "--protocol.terrains",
        "plane",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    doc = json.loads((out / "eval.json").read_text())
    assert doc["overall"]["n"] == 4
    assert {r["category"] for r in doc["tables"]["category"]} == {"cuboidal", "spherical"}
    assert sorted(e["tag"] for e in doc["episodes"]) == [0, 1, 2, 3]
    assert (out / "eval_height.png").is_file() and "success" in capsys.readouterr().out
    # the report names what its numbers depend on: the ProxSuite build, the QP rate on qp
    assert doc["header"]["proxsuite_build"] == "proxsuite.proxsuite_pywrap"
    assert "qp_decimation" not in doc["header"]  # a kinematic evaluation
    # scored with the 1 s hold, on objects the training pool never held
    assert doc["header"]["objects"] == "held_out" and doc["header"]["success_hold_s"] == 1.0
    assert all("success_first_crossing" in e for e in doc["episodes"])
    assert "first crossing" in (out / "eval.md").read_text()
    qp = tmp_path / "qp"
    args[args.index("--out") + 1] = str(qp)
    args += ["--backend", "qp", "--qp-decimation", "2", "--protocol.episodes-per-category", "1"]
    args += ["--protocol.categories", "cuboidal", "--qp-physics-dt", "0.005"]
    assert main(args) == 0
    header = json.loads((qp / "eval.json").read_text())["header"]
    assert header["backend"] == "qp" and header["qp_decimation"] == 2
    assert header["qp_physics_dt"] == 0.005
    same = tmp_path / "in_distribution"
    args[args.index("--out") + 1] = str(same)
    assert main([*args, "--in-distribution"]) == 0
    assert json.loads((same / "eval.json").read_text())["header"]["objects"] == "train"


def test_play_writes_gif(tiny_run, tmp_path):
    out = tmp_path / "ep.gif"
    args = [
        "play",
        "--checkpoint",
        str(tiny_run / "latest.pt"),
        "--out",
        str(out),
        "--steps",
        "2",
        "--width",
        "64",
        "--height",
        "48",
        "--frames-per-step",
        "2",
    ]
    assert main(args) == 0
    assert out.read_bytes()[:6] in (b"GIF89a", b"GIF87a")


def test_cli_rejects_bad_input(tmp_path, capsys):
    assert main(["train", "--env.num-envs", "0", "--log-root", str(tmp_path)]) == 2
    assert "num_envs" in capsys.readouterr().err
    assert main(["eval", "--checkpoint", str(tmp_path / "missing.pt")]) == 2
    assert "checkpoint" in capsys.readouterr().err
    assert main(["eval", "--qp-decimation", "0", "--out", str(tmp_path / "e")]) == 2
    assert "qp_decimation" in capsys.readouterr().err
    assert main(["train", "--env.qp-decimation", "2", "--log-root", str(tmp_path)]) == 2
    assert "qp_decimation is only used" in capsys.readouterr().err
    assert main(["eval", "--qp-physics-dt", "0.01", "--out", str(tmp_path / "e")]) == 2
    assert "qp_physics_dt" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("extra", [["--method", "two_stage"], ["--ablation", "non_phased"]])
def test_train_baselines_and_ablations_run(tmp_path, extra):
    args = [
        "train",
        *TINY_ENV,
        "--iterations",
        "1",
        "--algo.num-steps-per-env",
        "4",
        "--log-root",
        str(tmp_path),
        "--run-name",
        "b",
        "--no-progress",
        *extra,
    ]
    assert main(args) == 0
    cfg = json.loads((tmp_path / "b" / "config.json").read_text())
    summary = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert Path(summary["checkpoint"]).is_file()
    if "non_phased" in extra:
        assert cfg["config"]["env"]["backend"] == "non_phased"


def test_export_writes_policies_that_match_the_checkpoint(tiny_run, tmp_path):
    import torch

    out = tmp_path / "x"
    assert main(["export", "--checkpoint", str(tiny_run / "latest.pt"), "--out", str(out)]) == 0
    student = torch.jit.load(str(out / "student.jit.pt"))
    teacher = torch.jit.load(str(out / "teacher.jit.pt"))
    from hlc.training.evaluate import load_policy
    from hlc.training.run_config import load_run_config
    from hlc.training.train import make_env

    env_cfg, algo, _ = load_run_config(tiny_run / "latest.pt")
    env = make_env(env_cfg.__class__(**{**env_cfg.__dict__, "workers": 1}))
    policy = load_policy(tiny_run / "latest.pt", env, algo)
    obs = env.get_observations()
    with torch.no_grad():
        ref = policy(obs)
        a_t = teacher(obs["proprio"], obs["privileged"], obs["shape_latent"])
        a_s = student(obs["proprio"], obs["points"], obs["points_mask"])
    roles = obs["role"][:, 0] > 0.5
    torch.testing.assert_close(a_t[~roles], ref[~roles])
    torch.testing.assert_close(a_s[roles], ref[roles])


def test_play_mp4_from_a_fresh_process_without_mujoco_gl(tiny_run, tmp_path):
    # The console script must choose a headless GL itself (MuJoCo fixes it at import).
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    out = tmp_path / "ep.mp4"
    cmd = [
        sys.executable,
        "-m",
        "hlc.cli",
        "play",
        "--checkpoint",
        str(tiny_run / "latest.pt"),
        "--out",
        str(out),
        "--steps",
        "2",
        "--width",
        "64",
        "--height",
        "48",
    ]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert out.stat().st_size > 1000 and out.read_bytes()[4:8] == b"ftyp"


def test_train_lowlevel_writes_a_loadable_policy(tmp_path, capsys):
    from hlc.locomotion import load_policy

    run = tmp_path / "ll"
    args = ["train-lowlevel", "--rounds", "1", "--ticks", "10", "--envs-per-worker", "1"]
    rc = main([*args, "--workers", "1", "--epochs", "1", "--run-dir", str(run)])
    assert rc == 0
    policy = load_policy(run / "policy.pt")
    assert policy.variant == "legs"
    assert policy.provenance["command"].startswith("hlc train-lowlevel --rounds 1")
    assert {"config.json", "history.json", "summary.json", "policy.pt"} <= {
        p.name for p in run.iterdir()
    }


def test_train_lowlevel_rejects_bad_input(tmp_path, capsys):
    run = tmp_path / "ll"
    assert main(["train-lowlevel", "--variant", "arms", "--run-dir", str(run)]) == 2
    assert main(["train-lowlevel", "--rounds", "0", "--run-dir", str(run)]) == 2
    assert "rounds must be an integer >= 1" in capsys.readouterr().err
    assert not run.exists()  # nothing written before the error


def test_train_lowlevel_ppo_stage_from_a_checkpoint(tmp_path, capsys):
    from hlc.locomotion import load_policy

    run = tmp_path / "ppo"
    init = "hlc/assets/locomotion/legs.pt"
    args = ["train-lowlevel", "--rounds", "0", "--init-checkpoint", init, "--run-dir", str(run)]
    assert main([*args, "--ppo-iterations", "1", "--ppo-envs", "4"]) == 0
    policy = load_policy(run / "policy.pt")
    assert policy.provenance["trainer"].startswith("hlc.locomotion.finetune")
    assert policy.provenance["dagger"]["command"].startswith("hlc train-lowlevel")
    summary = json.loads((run / "summary.json").read_text())
    assert summary["ppo"]["iterations"] == 1
    assert main([*args, "--variant", "full", "--ppo-iterations", "1"]) == 2  # legs only

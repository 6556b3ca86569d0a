"""The shipped teacher + student policy (hlc/assets/policy) loads, acts and moves objects."""

from pathlib import Path

import torch

from hlc.evaluation import EvalProtocol, EvalSampler
from hlc.training.evaluate import load_policy
from hlc.training.run_config import load_run_config
from hlc.training.train import make_env

ASSETS = Path(__file__).resolve().parents[2] / "hlc" / "assets"
POLICY = ASSETS / "policy" / "latest.pt"
#: fine-tuned on the ``rl`` low level from POLICY (hlc/assets/policy_rl/README.md)
POLICY_RL = ASSETS / "policy_rl" / "latest.pt"
#: fine-tuned on the ``qp`` low level (QP every 4th physics step) from POLICY
POLICY_QP = ASSETS / "policy_qp" / "latest.pt"


def _run(role: str, episodes: int, checkpoint: Path = POLICY) -> list[dict]:
    env_cfg, algo, _ = load_run_config(checkpoint)
    env_cfg = env_cfg.__class__(
        **{
            **env_cfg.__dict__,
            "num_envs": episodes,
            "workers": 1,
            "teacher_fraction": 1.0 if role == "teacher" else 0.0,
            "terrains": ("plane",),
            "pool_size": 6,
        }
    )
    protocol = EvalProtocol(
        episodes_per_category=episodes // 6,
        terrains=("plane",),
        start_distances=(0.1, 0.3),
        table_height_range=(0.15, 0.45),
        seed=3,
    )
    env = make_env(env_cfg, sampler=EvalSampler(protocol))
    policy = load_policy(checkpoint, env, algo)
    obs = env.get_observations()
    done: dict[int, dict] = {}
    with torch.inference_mode():
        # a success's 1 s hold can run past the step budget
        for _ in range(env_cfg.episode_steps + env_cfg.success_hold_steps):
            action = policy(obs)
            assert torch.isfinite(action).all()
            obs, _, _, _ = env.step(action)
            for e in env.last_episodes:
                if e["tag"] >= 0:
                    done.setdefault(e["tag"], e)
            if len(done) == protocol.num_episodes:
                break
    return list(done.values())


# Two seeded episodes per category on the plane, tables 0.15-0.45 m, starts 0.1/0.3 m. An
# untrained policy moves ~1 object in 12 (random actions: ~6 %). The policies were trained
# when an episode ended at the first 0.1 m of displacement: scored that way (the records'
# success_first_crossing) the teacher moved 12 of 12 and the student 12 of 12. Scored as
# the env does now (the object still on its support or held 1 s later) the teacher keeps
# 7 and the student 8: they go on pushing and knock objects off the table. The bounds leave room for
# floating-point differences between machines (contact-rich episodes diverge), not for a
# broken policy.


def _moved(episodes: list[dict]) -> tuple[int, int]:
    """Return (successes, successes at the first crossing) of ``episodes``."""
    return sum(e["success"] for e in episodes), sum(e["success_first_crossing"] for e in episodes)


def test_shipped_teacher_moves_objects():
    episodes = _run("teacher", 12)
    assert len(episodes) == 12
    held, first = _moved(episodes)
    assert first >= 9 and held >= 5, [e["outcome"] for e in episodes]


def test_shipped_student_moves_objects_from_its_cameras():
    episodes = _run("student", 12)
    assert len(episodes) == 12 and all(e["role"] == "student" for e in episodes)
    held, first = _moved(episodes)
    assert first >= 8 and held >= 6, [e["outcome"] for e in episodes]


def test_shipped_rl_student_moves_objects_on_the_learned_low_level():
    # the same 12 episodes on the rl backend (its config's): at the first crossing 8 of
    # 12, held 1 s 3 of 12 (the others are pushed off the table after moving); the
    # kinematic-trained policy it started from moves 10 % of its objects on rl
    # (benchmarks/results/eval_backends.md), mostly falling
    episodes = _run("student", 12, POLICY_RL)
    assert load_run_config(POLICY_RL)[0].backend == "rl"
    assert len(episodes) == 12
    held, first = _moved(episodes)
    assert first >= 6 and held >= 2, [e["outcome"] for e in episodes]


def test_shipped_qp_student_moves_objects_on_the_model_based_low_level():
    # the same 12 episodes on the qp backend with the QP every 4th physics step (its
    # config's): at the first crossing 10 of 12, held 1 s 7 (the kinematic-trained policy it
    # started from: 8 of 12, the rest timeouts; an untrained one moves ~6 %). The bound
    # guards a broken policy or low level; the fine-tuning's gain is measured in
    # benchmarks/results/eval_backends_qp_ft*.md (60 held-out episodes), not asserted here
    env_cfg = load_run_config(POLICY_QP)[0]
    assert env_cfg.backend == "qp" and env_cfg.qp_decimation == 4
    episodes = _run("student", 12, POLICY_QP)
    assert len(episodes) == 12
    held, first = _moved(episodes)
    assert first >= 7 and held >= 5, [e["outcome"] for e in episodes]

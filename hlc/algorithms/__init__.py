"""Concurrent teacher-student PPO on rsl-rl, its networks, exports and the two-stage baseline.

Usage::

    cfg = TeacherStudentConfig(use_rec_loss=True)          # every hyper-parameter, validated
    torch.manual_seed(cfg.seed)
    runner = OnPolicyRunner(env, make_train_cfg(cfg), log_dir, device="cpu")
    runner.learn(300)                                       # loss dict: surrogate, value, ..., rec
    export_jit(runner.alg.get_policy(), "student.pt", "student")   # or export_onnx, "teacher"

``make_train_cfg`` names ``hlc.algorithms.teacher_student_ppo:TeacherStudentPPO`` (also
resolvable as ``hlc.algorithms:TeacherStudentPPO``) and routes the env's groups by name
(:func:`obs_groups`). The two-stage baseline: :func:`run_two_stage`.
"""

from hlc.algorithms.config import TeacherStudentConfig, make_train_cfg, obs_groups
from hlc.algorithms.export import StudentPolicy, TeacherPolicy, export_jit, export_onnx
from hlc.algorithms.student_encoder import StudentEncoder
from hlc.algorithms.teacher_encoder import TeacherEncoder
from hlc.algorithms.teacher_student_actor import TeacherStudentActor
from hlc.algorithms.teacher_student_ppo import TeacherStudentPPO
from hlc.algorithms.two_stage import TwoStageResult, run_two_stage, two_stage_train_cfgs

__all__ = [
    "StudentEncoder",
    "StudentPolicy",
    "TeacherEncoder",
    "TeacherPolicy",
    "TeacherStudentActor",
    "TeacherStudentConfig",
    "TeacherStudentPPO",
    "TwoStageResult",
    "export_jit",
    "export_onnx",
    "make_train_cfg",
    "obs_groups",
    "run_two_stage",
    "two_stage_train_cfgs",
]

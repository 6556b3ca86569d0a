"""Concurrent teacher-student PPO on rsl-rl, its networks, exports and the two-stage baseline.

``train_cfg["algorithm"]["class_name"] = "hlc.algorithms:TeacherStudentPPO"`` (or the fully
qualified name from :mod:`hlc.algorithms.config`) runs it with rsl-rl's ``OnPolicyRunner``.
"""

from hlc.algorithms.config import TeacherStudentConfig, make_train_cfg, obs_groups
from hlc.algorithms.export import StudentPolicy, TeacherPolicy, export_jit, export_onnx
from hlc.algorithms.student_encoder import StudentEncoder
from hlc.algorithms.teacher_encoder import TeacherEncoder
from hlc.algorithms.teacher_student_actor import TeacherStudentActor
from hlc.algorithms.teacher_student_ppo import TeacherStudentPPO

__all__ = [
    "StudentEncoder",
    "StudentPolicy",
    "TeacherEncoder",
    "TeacherPolicy",
    "TeacherStudentActor",
    "TeacherStudentConfig",
    "TeacherStudentPPO",
    "export_jit",
    "export_onnx",
    "make_train_cfg",
    "obs_groups",
]

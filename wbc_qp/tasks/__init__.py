"""Motion and force tasks of the whole-body QPs."""

from wbc_qp.tasks.base_task import BaseTask
from wbc_qp.tasks.com_task import ComTask
from wbc_qp.tasks.contact_force_task import ContactForceTask
from wbc_qp.tasks.frame_task import FrameOrientationTask, FramePositionTask, FrameTask
from wbc_qp.tasks.posture_task import PostureTask
from wbc_qp.tasks.task import Task

__all__ = [
    "BaseTask",
    "ComTask",
    "ContactForceTask",
    "FrameOrientationTask",
    "FramePositionTask",
    "FrameTask",
    "PostureTask",
    "Task",
]

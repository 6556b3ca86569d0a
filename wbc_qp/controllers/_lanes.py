"""What the controllers' one-kernel lanes share: the tasks' array check and the retry wait.

A lane's kernel reads the tasks' arrays through tables of their addresses, so it may run
only while each of those arrays is still the task's (a task replaces one on
``set_weight``, a new gain or target array, ``set_target``): :class:`TaskArrays` checks
that by identity and keeps the arrays alive. :class:`Backoff` spaces out the tries to
make a lane while a structure is not a plain one.
"""

from __future__ import annotations

import operator
from collections.abc import Hashable, Sequence

from wbc_qp.tasks import task as _task
from wbc_qp.tasks.task import WATCHED_ATTRIBUTES, Task

#: a task's weight (every task's weight is in the enabled-task check's table)
_WEIGHT = operator.attrgetter("weight")
#: a task's count of rebound watched attributes (``Task.rebinds``)
_REBINDS = operator.attrgetter("rebinds")

#: the attributes of a task that the fused build's parameter gather reads, per kind (1
#: frame, 2 base, 3 posture; ``_Fused.kinds``)
_KIND_ATTRS = {
    1: ("weight", "kp", "kd", "target_velocity", "target_acceleration", "_target"),
    2: (
        "weight", "kp", "kd", "target_velocity", "target_acceleration", "_target",
        "target_velocity_world",
    ),
    3: ("weight", "kp", "kd", "target_velocity", "target_acceleration", "target"),
}  # fmt: skip


assert all(set(a) <= WATCHED_ATTRIBUTES for a in _KIND_ATTRS.values())


class TaskArrays:
    """The task arrays a lane's tables point to, checked each tick.

    They hold while the task list is the same and none of its tasks had a watched
    attribute rebound since (``Task.rebinds``: one integer per task, bumped by
    ``Task.__setattr__`` when a weight, gain, target or feed-forward is bound to another
    object; arrays changed in place need no check). The arrays are kept alive.

    Args:
        tasks: the formulation's task list (every weight: the enabled-task check's table
            points to all of them, enabled or not).
        enabled: the enabled tasks the parameter gather reads, with their kinds.
        kinds: ``_Fused.kinds`` of ``enabled``.
    """

    __slots__ = ("tasks", "weights", "keys", "counts", "epoch")

    def __init__(self, tasks: Sequence[Task], enabled: Sequence[Task], kinds: Sequence[int]):
        self.tasks = list(tasks)
        self.weights = tuple(map(_WEIGHT, tasks))
        self.keys = tuple(
            operator.attrgetter(*_KIND_ATTRS[k])(t) for t, k in zip(enabled, kinds, strict=True)
        )
        self.counts = list(map(_REBINDS, tasks))
        self.epoch = _task.REBIND_EPOCH[0]

    def hold(self, tasks: list[Task]) -> bool:
        """Whether ``tasks`` is the same list of tasks, none of them rebound since."""
        # (tasks compare by identity)
        if tasks != self.tasks:
            return False
        epoch = _task.REBIND_EPOCH[0]
        if epoch == self.epoch:  # no task anywhere rebound a watched attribute since
            return True
        if list(map(_REBINDS, tasks)) != self.counts:
            return False
        self.epoch = epoch  # (another task's rebinding: these still hold)
        return True


class Backoff:
    """Per structure key: try to make a lane after 1, 2, 4 ... 64 ticks while it fails."""

    __slots__ = ("_wait",)

    def __init__(self) -> None:
        self._wait: dict[Hashable, tuple[int, int]] = {}

    def due(self, key: Hashable) -> bool:
        """Count one tick for ``key``; whether a try is due now."""
        wait, backoff = self._wait.get(key, (1, 1))
        if wait > 1:
            self._wait[key] = (wait - 1, backoff)
            return False
        self._wait[key] = (0, backoff)
        return True

    def tried(self, key: Hashable, made: bool) -> None:
        """Record the outcome of the try :meth:`due` allowed."""
        backoff = 1 if made else min(2 * self._wait.get(key, (0, 1))[1], 64)
        self._wait[key] = (backoff, backoff)

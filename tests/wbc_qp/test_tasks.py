import numpy as np
import pinocchio as pin
import pytest

from robots import arms, b1z1
from wbc_qp.constraints import JointLimits, PointContact
from wbc_qp.formulations import InverseDynamicsQP
from wbc_qp.model import RobotModel
from wbc_qp.solvers import ProxQPSolver
from wbc_qp.tasks import (
    BaseTask,
    ComTask,
    ContactForceTask,
    FrameOrientationTask,
    FramePositionTask,
    FrameTask,
    PostureTask,
)


@pytest.fixture(scope="module")
def robot():
    return RobotModel(b1z1.load_pinocchio(), actuated_joints=b1z1.ACTUATED_JOINTS)


def _random_state(robot, seed):
    rng = np.random.default_rng(seed)
    pin.seed(seed)
    q = pin.randomConfiguration(robot.model, -np.ones(robot.nq), np.ones(robot.nq))
    v = rng.normal(size=robot.nv)
    return q, v


def _make_tasks(robot):
    return [
        FrameTask(robot, "gripperStator", 1.0, 1.0),
        FramePositionTask(robot, "FL_foot"),
        FrameOrientationTask(robot, "link04"),
        ComTask(robot),
        BaseTask(robot, "trunk", weight=[1, 2, 3, 4, 5, 6]),
        PostureTask(robot),
    ]


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_task_jacobian_matches_finite_differences(robot, seed):
    # with the target at the current output, moving along v changes the error by -J v dt
    q, v = _random_state(robot, seed)
    robot.update(q, v)
    for task in _make_tasks(robot):
        if hasattr(task, "set_target_from_robot"):
            task.set_target_from_robot(robot)
        elif isinstance(task, BaseTask):
            task.set_target(robot.frame_placement(task.frame_id))
        elif isinstance(task, ComTask):
            pin.centerOfMass(robot.model, robot.data, q)
            task.set_target(robot.data.com[0].copy())
        else:
            task.set_target(q)
        e0 = task.compute_error(robot)
        J = task.compute_jacobian(robot)
        eps = 1e-7
        robot.update(pin.integrate(robot.model, q, v * eps), v)
        fd = (task.compute_error(robot) - e0) / eps
        robot.update(q, v)
        np.testing.assert_allclose(fd, -J @ v, atol=1e-5, err_msg=task.name)


def test_drift_matches_finite_difference_of_task_velocity(robot):
    q, v = _random_state(robot, 5)
    for task in _make_tasks(robot)[:4]:
        robot.update(q, v)
        J0 = task.compute_jacobian(robot).copy()
        drift = task.compute_drift(robot)
        eps = 1e-7
        q1 = pin.integrate(robot.model, q, v * eps)
        robot.update(q1, v)
        J1 = task.compute_jacobian(robot)
        # d/dt (J v) at a = 0; for frame tasks the world-axes angular part is exact,
        # the linear part is the classical (not spatial) acceleration
        np.testing.assert_allclose((J1 @ v - J0 @ v) / eps, drift, atol=1e-4, err_msg=task.name)


def _stand_qp(robot, ee_weight):
    q = b1z1.stand_configuration(robot.model)
    robot.update(q, np.zeros(robot.nv))
    ee = FrameTask(robot, "gripperStator", ee_weight or 0.0, ee_weight or 0.0)
    ee.set_target(pin.SE3(np.eye(3), np.array([0.6, 0.0, 0.6])))
    posture = PostureTask(robot, 0.1)
    posture.set_target(q)
    base = BaseTask(robot, "trunk", 10.0)
    base.set_target(robot.frame_placement(base.frame_id))
    contacts = [PointContact(robot, f) for f in b1z1.FOOT_FRAMES]
    tasks = [base, posture] + ([ee] if ee_weight is not None else [])
    return InverseDynamicsQP(
        robot, tasks, contacts, ContactForceTask(1e-4, 60.9), JointLimits(robot)
    )


def test_zero_weight_equals_disabled(robot):
    with_zero = _stand_qp(robot, 0.0).build()
    without = _stand_qp(robot, None).build()
    np.testing.assert_allclose(with_zero.H, without.H)
    np.testing.assert_allclose(with_zero.g, without.g)
    x0 = ProxQPSolver().solve(with_zero).x
    x1 = ProxQPSolver().solve(without).x
    np.testing.assert_allclose(x0, x1, atol=1e-8)
    # and a positive weight does change the problem
    assert not np.allclose(_stand_qp(robot, 1.0).build().g, without.g)


def test_bad_task_arguments(robot):
    with pytest.raises(ValueError, match="weight must be"):
        PostureTask(robot, weight=-1.0)
    with pytest.raises(ValueError, match="position_weight must be a scalar or have shape"):
        FrameTask(robot, "trunk", position_weight=[1.0, 2.0])
    with pytest.raises(ValueError, match="frame 'nope' is not in the model"):
        FrameTask(robot, "nope")
    with pytest.raises(ValueError, match="fmax must be finite and > fmin"):
        PointContact(robot, "FL_foot", fmin=10.0, fmax=5.0)


def test_fixed_base_arm_model():
    robot = RobotModel(arms.load_pinocchio("panda"))
    assert not robot.floating_base and robot.n_base == 0 and robot.na == robot.nv
    with pytest.raises(ValueError, match=r"q must have shape \(9,\)"):
        robot.update(np.zeros(3), np.zeros(9))


def test_public_names_and_no_simulator_imports():
    import subprocess
    import sys

    from robots.paths import robot_file

    urdf = str(robot_file("ur_description/urdf/ur5_robot.urdf"))
    code = (
        "import sys, wbc_qp;"
        f"m = wbc_qp.RobotModel.from_urdf({urdf!r});"
        "assert m.nv == 6 and not m.floating_base;"
        "bad = [k for k in ('mujoco', 'torch', 'robots', 'hlc') if k in sys.modules];"
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_enabled_follows_the_weight_however_it_changes(robot):
    task = FramePositionTask(robot, "FL_foot", 1.0)
    assert task.enabled
    task.weight[:] = 0.0  # in place
    assert not task.enabled
    task.weight[1] = 2.0
    assert task.enabled
    task.set_weight(0.0)  # reassigned
    assert not task.enabled
    task.weight = np.array([0.0, 0.0, 1.0])  # replaced by hand
    assert task.enabled
    task.weight = np.array([0, 0, 0])  # another dtype
    assert not task.enabled


def test_rebinding_a_watched_task_attribute_is_counted_and_nothing_else(robot):
    """The lanes' check: a weight, gain, target or feed-forward bound to another object
    moves the task's count; the same object again, in-place edits, other attributes and
    other tasks do not."""
    ee = FrameTask(robot, "gripperStator")
    posture = PostureTask(robot)
    steps = [
        (lambda: setattr(ee, "kp", ee.kp), 0),  # the same object
        (lambda: ee.kp.__setitem__(0, 5.0), 0),  # in place
        (lambda: ee.target.__setattr__("translation", np.ones(3)), 0),  # the SE3 in place
        (lambda: setattr(ee, "target", ee.target), 0),  # the property, the same SE3
        (lambda: setattr(ee, "name", "other"), 0),  # not watched
        (lambda: setattr(ee, "kp", np.full(6, 3.0)), 1),
        (lambda: ee.set_weight(2.0), 1),
        (lambda: ee.set_target(pin.SE3.Identity()), 1),  # the property binds _target
        (lambda: setattr(ee, "target_velocity", np.zeros(6)), 1),
        (lambda: setattr(posture, "target", posture.target.copy()), 1),  # a plain array
        (lambda: posture.set_target(posture.target), 1),  # set_target copies
    ]
    for i, (step, moves) in enumerate(steps):
        before = ee.rebinds, posture.rebinds
        step()
        assert ee.rebinds + posture.rebinds - sum(before) == moves, i
    other = PostureTask(robot)  # another task's rebinds are its own
    before = ee.rebinds, posture.rebinds
    other.set_target(other.target)
    assert (ee.rebinds, posture.rebinds) == before and other.rebinds > 0


def test_task_arrays_hold_until_one_of_their_tasks_rebinds(robot):
    """The lanes' task check: the process-wide count answers while nothing rebound;
    another task's rebinding costs one per-task check, and the arrays still hold."""
    from wbc_qp.controllers._lanes import TaskArrays
    from wbc_qp.tasks import task as task_module

    ee, posture, other = FrameTask(robot, "gripperStator"), PostureTask(robot), PostureTask(robot)
    tasks = [ee, posture]
    held = TaskArrays(tasks, tasks, [1, 3])
    assert held.hold(tasks) and held.hold(list(tasks))  # the same tasks, another list
    assert not held.hold([posture, ee]) and not held.hold([ee])
    epoch = task_module.REBIND_EPOCH[0]
    other.set_target(other.target)  # another task: the count moves, the arrays hold
    assert task_module.REBIND_EPOCH[0] > epoch
    assert held.hold(tasks) and held.epoch == task_module.REBIND_EPOCH[0]
    ee.kp[0] = 3.0  # in place: holds
    assert held.hold(tasks)
    ee.kp = ee.kp.copy()  # rebound: no longer
    assert not held.hold(tasks) and not held.hold(tasks)

"""CommandFrame: the planar frame that integrates the base command and holds the EE target.

The command frame is a planar pose ``(x, y, yaw)`` on the ground that integrates the
velocity command ``(v_x, yaw_rate)`` exactly (constant-twist arcs). The end-effector target
is stored relative to it, so it walks with the robot when the robot is told to walk and
stays fixed in the world when it stands. End-effector deltas (translation in [m] and
rotation vector in [rad], both in the frame) accumulate into the relative target, which
may be clipped to a :class:`ReachSet`: a shell around the shoulder and a height band above
the ground (so a command that keeps pushing cannot wind the target up far out of reach).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from wbc_qp.exceptions import ConfigurationError
from wbc_qp.locomotion import _checks


def rz(yaw: float) -> np.ndarray:
    """Return the rotation matrix (3, 3) about z by ``yaw`` [rad]."""
    c, s = math.cos(yaw), math.sin(yaw)  # math: scalar speed, numpy's per-call overhead
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class ReachSet:
    """Where the EE target may be, in the command frame.

    Attributes:
        radius: min/max distance in [m] of the target from the shoulder.
        height: min/max height in [m] of the target above the ground.
    """

    radius: tuple[float, float]
    height: tuple[float, float]


def clip_to_reach(p: np.ndarray, shoulder: np.ndarray, reach: ReachSet) -> np.ndarray:
    """Return ``p`` (3,) [m] clipped to ``reach`` around ``shoulder`` (3,), command frame.

    The height band first, then the shell (radially), then the height band again.
    """
    p = np.array(p, dtype=float)
    z_lo, z_hi = reach.height
    r_lo, r_hi = reach.radius
    p[2] = min(max(p[2], z_lo), z_hi)
    d = p - shoulder
    dist = math.sqrt(d.dot(d))  # np.linalg.norm's own formula, without its overhead
    if dist > r_hi or dist < r_lo:
        p = shoulder + d / max(dist, 1e-9) * min(max(dist, r_lo), r_hi)
        p[2] = min(max(p[2], z_lo), z_hi)
    return p


class CommandFrame:
    """Planar command frame plus the EE target relative to it.

    Public state: :attr:`xy` (2,) [m] and :attr:`yaw` [rad] of the frame in the world,
    :attr:`ground` [m] the height of its origin, :attr:`ee_rel` the EE target in the frame
    (``pinocchio.SE3``, may be assigned) and :attr:`shoulder` (3,) [m] the centre of the
    reach set in the frame. The methods rebind :attr:`xy` (never write into it), so a
    ``copy.copy`` of a frame is independent.

    Args:
        shoulder: shoulder position (3,) [m] in the command frame (reach-set centre).

    Raises:
        ConfigurationError: if ``shoulder`` is not a finite (3,) vector.
    """

    def __init__(self, shoulder: np.ndarray) -> None:
        self.shoulder = _checks.vector("shoulder", shoulder, (3,))
        self.xy = np.zeros(2)
        self.yaw = 0.0
        self.ground = 0.0
        self.ee_rel = pin.SE3.Identity()
        self._heading_key: tuple[float, float] | None = None
        self._heading = np.eye(3)

    def reset(self, x: float, y: float, yaw: float, ground: float, ee_world: pin.SE3) -> None:
        """Put the frame at ``(x, y, yaw)`` on ground ``ground`` [m]; EE target ``ee_world``."""
        self.xy = np.array([x, y], dtype=float)
        self.yaw = float(yaw)
        self.ground = float(ground)
        self.ee_rel = self.placement().inverse() * ee_world

    def move_to(self, xy: np.ndarray, yaw: float) -> None:
        """Put the frame at ``xy`` (2,) [m] and ``yaw`` [rad]; the relative EE target is kept."""
        self.xy = np.array(xy[:2], dtype=float)
        self.yaw = yaw

    def heading(self) -> np.ndarray:
        """Return ``rz(self.yaw)`` (3, 3), read-only: cached for the last yaw it was asked at.

        Callers ask for it several times at the same yaw.
        """
        yaw = self.yaw
        key = (yaw, math.copysign(1.0, yaw))  # the sign tells -0.0 from 0.0 (rz differs)
        if key != self._heading_key:
            rot = rz(yaw)
            rot.flags.writeable = False
            self._heading, self._heading_key = rot, key
        return self._heading

    def placement(self) -> pin.SE3:
        """Return the frame as a world placement (origin on the ground)."""
        return pin.SE3(self.heading(), np.array([self.xy[0], self.xy[1], self.ground]))

    def integrate(self, v_x: float, yaw_rate: float, dt: float) -> None:
        """Move along the arc of speed ``v_x`` [m/s] and ``yaw_rate`` [rad/s] for ``dt`` [s]."""
        w, v, yaw = yaw_rate, v_x, self.yaw
        if abs(w) > 1e-9:
            dx = v / w * (math.sin(yaw + w * dt) - math.sin(yaw))
            dy = -v / w * (math.cos(yaw + w * dt) - math.cos(yaw))
        else:
            dx, dy = v * dt * math.cos(yaw), v * dt * math.sin(yaw)
        self.xy = np.array([self.xy[0] + dx, self.xy[1] + dy])
        self.yaw = yaw + w * dt

    def hold_near(self, xy: np.ndarray, yaw: float, max_distance: float, max_yaw: float) -> None:
        """Pull the frame within ``max_distance`` [m] of ``xy`` (2,), ``max_yaw`` [rad] of ``yaw``.

        Integrated open loop, the frame runs away from a base that lags (turning while
        walking backward, a push): an EE target fixed in it then leaves the arm's reach.
        Holding it near the base reference (itself held near the measured base) prevents
        that. The yaws are compared unwrapped (both wind up with turning).
        """
        d = self.xy - xy
        n = math.hypot(d[0], d[1])
        if n > max_distance:
            self.xy = xy + d * (max_distance / n)
        dy = self.yaw - yaw
        if abs(dy) > max_yaw:
            self.yaw = yaw + math.copysign(max_yaw, dy)

    def apply_delta(self, delta: np.ndarray, reach: ReachSet | None = None) -> None:
        """Accumulate ``delta`` (6,) into the relative target, then clip it to ``reach``.

        ``delta``: translation [m] and rotation vector [rad] in the frame; the rotation
        is applied on the left (``exp(delta[3:]) R``).
        """
        rel = self.ee_rel
        p = rel.translation + delta[:3]
        if reach is not None:
            p = self.clip(p, reach)
        self.ee_rel = pin.SE3(pin.exp3(np.asarray(delta[3:])) @ rel.rotation, p)

    def clip(self, p: np.ndarray, reach: ReachSet) -> np.ndarray:
        """Return ``p`` (3,) [m] (command frame) clipped to the reach set."""
        return clip_to_reach(p, self.shoulder, reach)

    def clip_target(self, reach: ReachSet) -> None:
        """Clip the relative EE target's position to ``reach`` (its rotation is kept)."""
        rel = self.ee_rel
        self.ee_rel = pin.SE3(rel.rotation, self.clip(rel.translation, reach))

    def set_ee_target(self, ee_world: pin.SE3) -> None:
        """Set the EE target to the world placement ``ee_world`` (stored relative to the frame)."""
        if not isinstance(ee_world, pin.SE3):
            raise ConfigurationError(f"ee_world must be a pinocchio.SE3; got {ee_world!r}")
        self.ee_rel = self.placement().inverse() * ee_world

    def ee_target(self) -> pin.SE3:
        """Return the EE target in the world."""
        return self.placement() * self.ee_rel

    def ee_target_velocity(self, v_x: float, yaw_rate: float) -> np.ndarray:
        """Return the world velocity (6,) of the EE target under the command (linear, angular)."""
        target = self.ee_target().translation
        lin = np.array([v_x * np.cos(self.yaw), v_x * np.sin(self.yaw), 0.0])
        r = target - np.array([self.xy[0], self.xy[1], self.ground])
        lin += np.cross([0.0, 0.0, yaw_rate], r)
        return np.concatenate([lin, [0.0, 0.0, yaw_rate]])

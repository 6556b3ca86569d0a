"""Raibert-heuristic footholds with velocity feedback, yaw and reach clamping."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import NamedTuple

import numpy as np

from wbc_qp.exceptions import ConfigurationError
from wbc_qp.locomotion import _checks
from wbc_qp.locomotion._planar import integrate_twist_xy

GroundHeight = Callable[[float, float], float]
"""Ground height in [m] at a world point ``(x, y)`` in [m]."""


class Foothold(NamedTuple):
    """A planned foothold."""

    position: np.ndarray
    """Target of the foot frame in world coordinates in [m], (3,)."""
    hip: np.ndarray
    """The hip's predicted position at touch-down, projected to the ground, in [m], (3,)."""
    clamped: bool
    """Whether the step was shortened to :attr:`FootholdPlanner.max_step`."""


class FootholdPlanner:
    """Plan where each swing foot lands (Raibert heuristic, as in the MIT Cheetah software).

    For a leg that touches down in ``t_td`` and then stands for ``T_st``, the base is
    predicted from its measured pose under the *commanded* twist (base-frame ``v_cmd`` and
    yaw rate ``w_cmd``, held constant, integrated exactly along the arc). With ``hip(t)`` the
    predicted hip position::

        foothold = hip(t_td) + clamp(hip(t_td + T_st / 2) - hip(t_td) + k_v (v - v_cmd_w))

    The first term is the hip at touch-down; the second is Raibert's ``v_hip T_st / 2``,
    which holds the hip's tangential velocity from the yaw rate (front and hind feet step
    sideways in opposite directions when turning); the last is the velocity feedback, with
    ``v`` the measured and ``v_cmd_w`` the commanded base velocity in the world frame. The
    sum is clamped to :attr:`max_step` (a disc around the hip: the leg's reach) and its
    height set to the ground height plus :attr:`foot_height`.

    :meth:`plan` is stateless; :meth:`target` also freezes a leg's foothold for the last
    :attr:`freeze_fraction` of its swing, so the swing trajectory is not re-targeted just
    before touch-down.
    """

    def __init__(
        self,
        hip_offsets: Mapping[str, np.ndarray],
        *,
        k_v: float = 0.1,
        max_step: float = 0.3,
        ground_height: float | GroundHeight = 0.0,
        foot_height: float = 0.0,
        freeze_fraction: float = 0.15,
    ) -> None:
        """Create a planner.

        Args:
            hip_offsets: per leg, the nominal hip position in the base frame in [m], (2,) or
                (3,); only x and y are used.
            k_v: velocity-feedback gain in [s], >= 0.
            max_step: largest horizontal distance in [m] of a foothold from the hip at
                touch-down, > 0.
            ground_height: ground height in [m], a constant or a callable ``(x, y) -> z``
                of world coordinates in [m].
            foot_height: height of the foot frame above the ground when in contact in [m]
                (the sphere radius when the foot frame is the sphere's centre).
            freeze_fraction: final fraction of the swing in [0, 1) during which
                :meth:`target` holds the foothold; 0 never freezes.

        Raises:
            ConfigurationError: naming the argument, if one is out of range or malformed.
        """
        if not isinstance(hip_offsets, Mapping) or not hip_offsets:
            raise ConfigurationError(
                f"hip_offsets must be a non-empty mapping leg -> (x, y); got {hip_offsets!r}"
            )
        self._hips = {
            leg: _checks.vector(f"hip_offsets[{leg!r}]", offset, (2, 3))[:2]
            for leg, offset in hip_offsets.items()
        }
        self._hip_xy = {leg: (float(h[0]), float(h[1])) for leg, h in self._hips.items()}
        self._k_v = _checks.non_negative("k_v", k_v)
        self._max_step = _checks.positive("max_step", max_step)
        if callable(ground_height):
            self._ground: GroundHeight = ground_height
        else:
            height = _checks.finite("ground_height", ground_height)
            self._ground = lambda x, y: height
        self._foot_height = _checks.finite("foot_height", foot_height)
        self._freeze = _checks.finite("freeze_fraction", freeze_fraction)
        if not 0.0 <= self._freeze < 1.0:
            raise ConfigurationError(f"freeze_fraction must be in [0, 1); got {self._freeze}")
        self._frozen: dict[str, Foothold] = {}

    @property
    def legs(self) -> tuple[str, ...]:
        """The leg names."""
        return tuple(self._hips)

    @property
    def max_step(self) -> float:
        """Largest horizontal distance in [m] of a foothold from the hip at touch-down."""
        return self._max_step

    @property
    def foot_height(self) -> float:
        """Height in [m] of the foot frame above the ground in contact."""
        return self._foot_height

    @property
    def freeze_fraction(self) -> float:
        """Final fraction of the swing during which :meth:`target` holds the foothold."""
        return self._freeze

    def hip_offset(self, leg: str) -> np.ndarray:
        """Return the hip's (x, y) in the base frame in [m], (2,)."""
        self._check_leg(leg)
        return self._hips[leg].copy()

    def plan(
        self,
        leg: str,
        *,
        base_position: np.ndarray,
        base_yaw: float,
        base_velocity: np.ndarray,
        command_velocity: np.ndarray,
        command_yaw_rate: float,
        time_to_touchdown: float,
        stance_duration: float,
    ) -> Foothold:
        """Return the foothold of ``leg`` (see the class doc).

        Args:
            leg: the leg's name.
            base_position: measured base position in the world in [m], (2,) or (3,).
            base_yaw: measured base yaw in the world in [rad].
            base_velocity: measured base linear velocity in the world in [m/s], (2,) or (3,).
            command_velocity: commanded base linear velocity ``(v_x, v_y)`` in the base frame
                in [m/s], (2,).
            command_yaw_rate: commanded yaw rate in [rad/s].
            time_to_touchdown: time in [s] until the foot lands, >= 0.
            stance_duration: duration in [s] of the stance that follows, >= 0.

        Raises:
            ConfigurationError: naming the argument, if ``leg`` is unknown or an input is malformed
                or not finite, or if the ground height is not finite there.
        """
        self._check_leg(leg)
        p = _checks.vector("base_position", base_position, (2, 3))[:2]
        yaw = _checks.finite("base_yaw", base_yaw)
        v = _checks.vector("base_velocity", base_velocity, (2, 3))[:2]
        v_cmd = _checks.vector("command_velocity", command_velocity, (2,))
        w_cmd = _checks.finite("command_yaw_rate", command_yaw_rate)
        t_td = _checks.non_negative("time_to_touchdown", time_to_touchdown)
        t_st = _checks.non_negative("stance_duration", stance_duration)

        # in Python floats: the same sums as the (2,) array expressions, without numpy's
        # per-call overhead (a plan costs ~5 us instead of ~25)
        px, py = float(p[0]), float(p[1])
        cx, cy = float(v_cmd[0]), float(v_cmd[1])
        ox, oy = self._hip_xy[leg]

        def hip(t: float) -> tuple[float, float]:
            dx, dy = integrate_twist_xy(yaw, cx, cy, w_cmd, t)
            c, s = math.cos(yaw + w_cmd * t), math.sin(yaw + w_cmd * t)
            return px + dx + (c * ox - s * oy), py + dy + (s * ox + c * oy)

        hx, hy = hip(t_td)
        mx, my = hip(t_td + 0.5 * t_st)
        c, s = math.cos(yaw), math.sin(yaw)
        k = self._k_v
        sx = mx - hx + k * (float(v[0]) - (c * cx - s * cy))
        sy = my - hy + k * (float(v[1]) - (s * cx + c * cy))
        length = math.hypot(sx, sy)
        clamped = length > self._max_step
        if clamped:
            sx, sy = sx * (self._max_step / length), sy * (self._max_step / length)
        xy = np.array((hx + sx, hy + sy))
        hip_td = np.array((hx, hy))
        return Foothold(
            position=np.append(xy, self._height(xy) + self._foot_height),
            hip=np.append(hip_td, self._height(hip_td)),
            clamped=clamped,
        )

    def target(self, leg: str, swing_phase: float, **state: object) -> Foothold:
        """Return :meth:`plan`'s foothold, held fixed late in the swing.

        Once ``swing_phase`` reaches ``1 - freeze_fraction`` the first foothold planned is
        returned until ``swing_phase`` drops below that again (the next swing).

        Args:
            leg: the leg's name.
            swing_phase: the leg's progress through its swing in [0, 1].
            **state: the keyword arguments of :meth:`plan`.
        """
        phase = _checks.finite("swing_phase", swing_phase)
        late = self._freeze > 0.0 and phase >= 1.0 - self._freeze
        if late and leg in self._frozen:
            return self._frozen[leg]
        foothold = self.plan(leg, **state)  # type: ignore[arg-type]
        if late:
            self._frozen[leg] = foothold
        else:
            self._frozen.pop(leg, None)
        return foothold

    def reset(self) -> None:
        """Forget the frozen footholds."""
        self._frozen.clear()

    def _check_leg(self, leg: str) -> None:
        if leg not in self._hips:
            raise ConfigurationError(f"leg must be one of {list(self._hips)}; got {leg!r}")

    def _height(self, xy: np.ndarray) -> float:
        z = float(self._ground(float(xy[0]), float(xy[1])))
        if not math.isfinite(z):
            raise ConfigurationError(f"ground_height must be finite; got {z} at {xy.tolist()}")
        return z

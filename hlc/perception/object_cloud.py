"""The student's object point cloud from the robot's two depth cameras.

Each frame, both ray-cast depth cameras cast a coarse image with geom-id segmentation
and noise; the pixels that see the object's geoms (a segmenter's output, allowed on a
real robot) are cast again in a zoomed window (:class:`FoveatedCamera`) and
back-projected into the base frame through the cameras' mounting (forward kinematics:
camera pose relative to the base body). No simulator ground truth of the object's pose
is read. Points of the last few frames are kept in a ring buffer in the world frame of
the robot's own odometry (the base pose the caller passes, from proprioception) and
re-expressed in the current base frame, so old points move with the robot; the buffer
also places the windows when a coarse image misses the object. The output is a random
subset of fixed size with a validity mask.

Measured on the B1 + Z1 scene (object straight ahead, stand pose, table 0-0.5 m, all six
categories): a frame of 48x36 coarse images plus windows (zoom up to 4) gives on average
220 / 116 / 65 / 40 object points at 0.6 / 0.8 / 1.0 / 1.2 m from the base (10th
percentile 89 / 53 / 29 / 17), as many as 192x144 images at a twelfth of the rays,
against 16 / 8 / 4 / 3 for the coarse images alone. Walking in from 0.8-1.2 m, the
K = 64 output holds >= 30 points in 92-99 % of frames. One frame costs ~0.85 ms with
coarse images every frame and ~0.6 ms with the default ``acquire_every = 3``
(``cloud_benchmark`` medians on this loaded 2-core machine, both cameras; about 40 % of
it is MuJoCo's ray casting, the rest numpy and Python). Closer than ~0.5 m from the
base the object is below the body camera's view, and the wrist camera sees it only when
the gripper hovers above it.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from hlc.perception.foveated_camera import FoveatedCamera
from robots.b1z1.constants import BASE_BODY, FRONT_CAMERA, WRIST_CAMERA
from robots.sensors import DepthCameraConfig


def _front_camera() -> DepthCameraConfig:
    return DepthCameraConfig(width=48, height=36, fovy=70.0, noise_std=0.002, seed=0)


def _wrist_camera() -> DepthCameraConfig:
    return DepthCameraConfig(width=48, height=36, fovy=80.0, noise_std=0.002, seed=1)


@dataclass(frozen=True)
class ObjectCloudConfig:
    """Cameras, accumulation and output size of :class:`ObjectCloudSensor`."""

    front_camera: DepthCameraConfig = field(default_factory=_front_camera)
    """The body camera's coarse image: resolution, field of view (the model's MuJoCo
    camera has 70 deg) and noise."""
    wrist_camera: DepthCameraConfig = field(default_factory=_wrist_camera)
    """The wrist camera's coarse image (the model's camera has 80 deg)."""
    zoom: int = 4
    """Resolution factor per axis of the window cast around the object, >= 1 (1: none)."""
    window_margin: int = 1
    """Coarse pixels added around the object's box on every side, >= 0."""
    window_rays: int = 1024
    """Ray budget of the window per camera, >= 1: the zoom drops (to 1: no window) as the
    object's box grows."""
    track: bool = True
    """Place the window also from the accumulated points of earlier frames."""
    acquire_every: int = 3
    """Cast the coarse images every this many frames, >= 1; in between, while earlier
    points exist, only the window placed from them is cast (needs ``track``), with the
    coarse image as a fallback when it sees nothing."""
    front_site: str = FRONT_CAMERA
    """Site of the body camera."""
    wrist_site: str = WRIST_CAMERA
    """Site of the wrist camera."""
    base_body: str = BASE_BODY
    """Body whose frame is the robot's base frame (cameras are mounted relative to it)."""
    num_points: int = 64
    """Output points K, >= 1."""
    history: int = 3
    """Frames kept in the ring buffer (the current one included), >= 1."""
    max_points_per_frame: int = 128
    """Points stored per frame at most (a random subset beyond), >= 1."""
    seed: int = 0
    """Seed of the subsampling generator, >= 0; each camera's noise is seeded from it and
    the camera configuration's own seed, so sensors of different seeds differ."""

    def __post_init__(self) -> None:
        for name in ("front_camera", "wrist_camera"):
            if not isinstance(getattr(self, name), DepthCameraConfig):
                raise ValueError(f"{name} must be a DepthCameraConfig; got {getattr(self, name)!r}")
        for name in ("front_site", "wrist_site", "base_body"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value:
                raise ValueError(f"{name} must be a non-empty string; got {value!r}")
        checks = (
            ("num_points", 1),
            ("history", 1),
            ("max_points_per_frame", 1),
            ("zoom", 1),
            ("window_margin", 0),
            ("window_rays", 1),
            ("acquire_every", 1),
        )
        for name, low in checks:
            _check_int(name, getattr(self, name), low)
        _check_int("seed", self.seed, 0)
        if not isinstance(self.track, bool):
            raise ValueError(f"track must be a bool; got {self.track!r}")


def _check_int(name: str, value: object, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}; got {value!r}")
    return int(value)


def _seeded(camera: DepthCameraConfig, seed: int) -> DepthCameraConfig:
    """Return ``camera`` with its noise seed mixed with the sensor's ``seed``."""
    mixed = int(np.random.SeedSequence([seed, camera.seed]).generate_state(1, np.uint64)[0])
    return replace(camera, seed=mixed >> 1)


def quat_to_mat(quat_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a (w, x, y, z) quaternion (normalized here).

    Raises:
        ValueError: if the quaternion is not a finite non-zero (4,) vector.
    """
    q = np.asarray(quat_wxyz, dtype=float)
    # plain-float checks and norm: cheaper than numpy's on 4 numbers, the same values
    # (np.linalg.norm of a vector is sqrt(q.dot(q)))
    finite = q.shape == (4,) and all(map(math.isfinite, q.tolist()))
    norm = math.sqrt(q.dot(q)) if finite else 0.0
    if not finite or norm < 1e-9:
        raise ValueError(f"base_quat_wxyz must be a finite non-zero (4,) quaternion; got {q}")
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, q / norm)
    return mat.reshape(3, 3)


class ObjectCloudSensor:
    """Segmented, noisy, partial object cloud in the base frame, accumulated over frames.

    Call :meth:`reset` at the start of an episode and :meth:`observe` once per
    high-level step. The output has a fixed size: ``(K, 3)`` points in [m] in the
    current base frame and a ``(K,)`` mask, 1 for real points and 0 for padding (zeros).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        object_geom_ids: Iterable[int],
        config: ObjectCloudConfig | None = None,
    ) -> None:
        """Attach both cameras to ``model``'s sites; segment the geoms ``object_geom_ids``.

        Raises:
            ValueError: if ``config`` is not an :class:`ObjectCloudConfig`, a site or the
                base body is missing, or a geom id is out of range.
        """
        config = ObjectCloudConfig() if config is None else config
        if not isinstance(config, ObjectCloudConfig):
            raise ValueError(f"config must be an ObjectCloudConfig or None; got {config!r}")
        ids = np.array(sorted(set(int(i) for i in object_geom_ids)), dtype=np.int32)
        if ids.size == 0 or ids.min() < 0 or ids.max() >= model.ngeom:
            raise ValueError(
                f"object_geom_ids must be one or more ids in [0, {model.ngeom}); got {ids.tolist()}"
            )
        base_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, config.base_body)
        if base_id < 0:
            raise ValueError(f"base_body {config.base_body!r} is not a body of the model")
        self.model = model
        self.config = config
        self.object_geom_ids = ids
        self.base_id = base_id
        for name in ("front_site", "wrist_site"):
            site = getattr(config, name)
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site) < 0:
                raise ValueError(f"{name} {site!r} is not a site of the model")
        self.cameras = tuple(
            FoveatedCamera(
                model,
                site,
                _seeded(cam, config.seed),
                config.zoom,
                config.window_margin,
                config.window_rays,
            )  # fmt: skip
            for site, cam in (
                (config.front_site, config.front_camera),
                (config.wrist_site, config.wrist_camera),
            )
        )
        self._frames: deque[np.ndarray] = deque(maxlen=config.history)
        self._rng = np.random.default_rng(config.seed)
        self._frame = 0
        self._last_rays = 0

    def reset(self) -> None:
        """Forget every stored frame (a new episode); the noise streams continue."""
        self._frames.clear()
        self._frame = 0

    @property
    def stored_points(self) -> int:
        """Number of points in the ring buffer."""
        return sum(len(f) for f in self._frames)

    @property
    def last_rays(self) -> int:
        """Rays both cameras cast in the last frame (coarse images plus windows)."""
        return self._last_rays

    def frame_points(
        self, data: mujoco.MjData, prior: np.ndarray | None = None, acquire: bool = True
    ) -> np.ndarray:
        """Render both cameras and return this frame's object points (n, 3) in the base frame.

        Camera poses relative to the base come from ``data``'s kinematics of the robot
        (``xpos``/``xmat`` of the base body, ``site_xpos``/``site_xmat`` of the cameras):
        forward kinematics, which a real robot has too. ``prior`` (m, 3), earlier points
        in the current base frame, places the zoomed windows when a coarse image misses.
        ``acquire`` False casts only the windows placed from ``prior``, and falls back to
        the coarse images if they see nothing.
        """
        base_pos = data.xpos[self.base_id]
        base_mat = data.xmat[self.base_id].reshape(3, 3)
        ids = self.object_geom_ids
        for cam in self.cameras:
            cam.rays = 0
        acquire = acquire or prior is None or len(prior) == 0
        out = [cam.points(data, ids, base_pos, base_mat, prior, acquire) for cam in self.cameras]
        if not acquire and not any(len(o) for o in out):
            out = [cam.points(data, ids, base_pos, base_mat, prior) for cam in self.cameras]
        self._last_rays = sum(cam.rays for cam in self.cameras)
        return np.concatenate(out)

    def observe(
        self, data: mujoco.MjData, base_pos: np.ndarray, base_quat_wxyz: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Add this frame and return the accumulated cloud in the current base frame.

        Args:
            data: the simulation, with kinematics computed (after ``mj_forward``/``mj_step``).
            base_pos: the base position in [m] in the odometry (world) frame, (3,).
            base_quat_wxyz: the base orientation in that frame, (w, x, y, z).

        Returns:
            ``points`` (K, 3) float32 in [m], base frame, and ``mask`` (K,) float32:
            1 for observed points, 0 (with zero points) for padding.
        """
        pos = np.asarray(base_pos, dtype=float)
        if pos.shape != (3,) or not all(map(math.isfinite, pos.tolist())):
            raise ValueError(f"base_pos must be a finite (3,) vector; got {pos}")
        mat = quat_to_mat(base_quat_wxyz)
        prior = None
        if self.config.track and self._frames:
            prior = (np.concatenate(self._frames) - pos) @ mat
        acquire = self._frame % self.config.acquire_every == 0
        self._frame += 1
        pts = self.frame_points(data, prior, acquire)
        cap = self.config.max_points_per_frame
        if len(pts) > cap:
            pts = pts.take(self._rng.choice(len(pts), cap, replace=False), axis=0)  # fast gather
        self._frames.append(pts @ mat.T + pos)  # odometry world frame
        return self._current(pos, mat)

    def _current(self, pos: np.ndarray, mat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Subsample the buffer to K points and express them in the base frame (pos, mat)."""
        k = self.config.num_points
        points = np.zeros((k, 3), np.float32)
        mask = np.zeros(k, np.float32)
        world = np.concatenate(self._frames)
        n = len(world)
        if n == 0:
            return points, mask
        if n > k:
            world = world.take(self._rng.choice(n, k, replace=False), axis=0)
            n = k
        points[:n] = (world - pos) @ mat
        mask[:n] = 1.0
        return points, mask

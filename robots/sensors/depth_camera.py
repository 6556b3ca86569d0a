"""Ray-cast depth camera on a MuJoCo site: no OpenGL, one ``mj_multiRay`` per image.

Camera frame (MuJoCo's camera convention): the camera looks along the site's -z axis,
+x is image right and +y is image up. Pixel ``(row, col)`` has row 0 at the top of the
image and its ray passes through the pixel centre ``(col + 0.5, row + 0.5)`` of a pinhole
camera with square pixels whose vertical field of view is ``fovy``.

Depth is z-depth along the optical axis in [m], not ray length. A pixel is *invalid*
where its ray misses, hits nearer than ``near`` or farther than ``far``, or drops out;
invalid pixels have ``depth == 0`` and ``geom_id == -1``, and valid ones ``depth > 0``
and ``geom_id >= 0`` (noise is clipped to ``[near, far]`` so this holds).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import mujoco
import mujoco.batch
import numpy as np

from robots.conventions import RAYCAST_GROUPS
from robots.sensors.pose import Pose
from robots.validation import (
    check_choice,
    check_finite,
    check_int,
    check_positive,
    check_range,
    check_seed,
)


@dataclass(frozen=True)
class DepthCameraConfig:
    """Resolution, optics and noise of a depth camera; validated when built."""

    width: int = 32
    """Image width in [pixels], >= 1."""
    height: int = 24
    """Image height in [pixels], >= 1."""
    fovy: float = 58.0
    """Vertical field of view in [deg], in (0, 180)."""
    near: float = 0.1
    """Near clip in [m], > 0: nearer hits are invalid."""
    far: float = 5.0
    """Far clip in [m], > near: farther hits are invalid."""
    noise_std: float = 0.002
    """Standard deviation of the Gaussian depth noise in [m], >= 0 (reference: +-2 mm)."""
    dropout: float = 0.0
    """Probability in [0, 1] that a valid pixel is independently made invalid."""
    seed: int = 0
    """Seed of the camera's noise generator, >= 0."""

    def __post_init__(self) -> None:
        check_int("width", self.width, 1)
        check_int("height", self.height, 1)
        fovy = float(check_finite("fovy", self.fovy))
        if not 0.0 < fovy < 180.0:
            raise ValueError(f"fovy must be in (0, 180) [deg]; got {fovy}")
        near = check_positive("near", self.near)
        far = float(check_finite("far", self.far))
        if far <= near:
            raise ValueError(f"far must be > near ({near}) [m]; got {far}")
        check_positive("noise_std", self.noise_std, allow_zero=True)
        check_range("dropout", self.dropout, 0.0, 1.0)
        check_seed("seed", self.seed)

    @property
    def focal_length(self) -> float:
        """Focal length in [pixels], the same along both image axes."""
        return 0.5 * self.height / math.tan(math.radians(self.fovy) / 2.0)


@functools.lru_cache(maxsize=32)
def camera_rays(config: DepthCameraConfig) -> np.ndarray:
    """Per-pixel rays in the camera frame, scaled to z = -1: ``point = ray * depth``.

    Args:
        config: the camera's resolution and field of view.

    Returns:
        Read-only (height, width, 3) array; ``[row, col]`` is the ray through that
        pixel's centre, with row 0 at the top.
    """
    f = config.focal_length
    cols = (np.arange(config.width) + 0.5 - 0.5 * config.width) / f
    rows = -(np.arange(config.height) + 0.5 - 0.5 * config.height) / f
    rays = np.empty((config.height, config.width, 3))
    rays[..., 0] = cols[None, :]
    rays[..., 1] = rows[:, None]
    rays[..., 2] = -1.0
    rays.flags.writeable = False
    return rays


@dataclass(frozen=True)
class DepthImage:
    """One rendered depth image, its segmentation and the camera pose it was cast from."""

    depth: np.ndarray
    """z-depth along the optical axis in [m], (H, W) float32; 0 where invalid."""
    geom_id: np.ndarray
    """Id of the geom each pixel's ray hit, (H, W) int32; -1 where invalid."""
    pose: Pose
    """The camera frame's world pose when the image was cast."""
    config: DepthCameraConfig
    """The configuration of the camera that cast it (intrinsics for back-projection)."""


class DepthBatch(NamedTuple):
    """Depth images of every simulation of a batch, one camera."""

    depth: np.ndarray
    """z-depth in [m], (n, H, W) float32; 0 where invalid."""
    geom_id: np.ndarray
    """Hit geom ids, (n, H, W) int32; -1 where invalid."""


class DepthCamera:
    """A depth camera attached to a site, ray-casting geoms of ``RAYCAST_GROUPS``.

    Noise and dropout come from a ``numpy`` Generator seeded with ``config.seed`` and
    owned by the camera: two cameras with the same seed produce the same sequence of
    images. Rays include static geoms and exclude no body, so the site must not lie
    inside a ray-cast geom.
    """

    def __init__(
        self, model: mujoco.MjModel, site: str, config: DepthCameraConfig | None = None
    ) -> None:
        """Attach the camera to the site named ``site`` of ``model``.

        Args:
            model: the model holding the site.
            site: the site's name.
            config: resolution, optics and noise; None for the defaults.

        Raises:
            ValueError: if ``site`` names no site of ``model`` or ``config`` is not a
                :class:`DepthCameraConfig`.
        """
        config = DepthCameraConfig() if config is None else config
        if not isinstance(config, DepthCameraConfig):
            raise ValueError(f"config must be a DepthCameraConfig or None; got {config!r}")
        names = [model.site(i).name for i in range(model.nsite)]
        check_choice("site", site, names)
        self.config = config
        self.site_name = site
        self.site_id = names.index(site)
        rays = camera_rays(self.config).reshape(-1, 3)
        norm = np.linalg.norm(rays, axis=1)
        self._dirs = rays / norm[:, None]  # unit directions in the camera frame
        self._dirs.flags.writeable = False
        self._zscale = 1.0 / norm  # ray length -> z-depth
        # the far plane's farthest point (an image corner) along a unit ray
        self._cutoff = self.config.far * float(norm.max())
        self._rng = np.random.default_rng(self.config.seed)

    @property
    def directions(self) -> np.ndarray:
        """Unit ray directions in the camera frame, (H * W, 3), row-major pixel order."""
        return self._dirs

    @property
    def shape(self) -> tuple[int, int]:
        """Image shape (height, width) in [pixels]."""
        return self.config.height, self.config.width

    def render(self, model: mujoco.MjModel, data: mujoco.MjData) -> DepthImage:
        """Cast one image from the site's pose in ``data`` (site_xpos, site_xmat).

        ``data`` must hold kinematics (after ``mj_forward``, ``mj_kinematics`` or ``mj_step``);
        the image shows the geoms where those kinematics put them, seen from the site pose
        they put it at (after ``mj_step``: the state before its last integration).
        """
        if self.site_id >= model.nsite:
            raise ValueError(f"model has no site {self.site_id} ({self.site_name!r})")
        pos = data.site_xpos[self.site_id].copy()
        mat = data.site_xmat[self.site_id].reshape(3, 3).copy()
        if not mat.any():
            raise RuntimeError("site_xmat is zero: run mujoco.mj_forward(model, data) first")
        nray = self._dirs.shape[0]
        vec = self._dirs @ mat.T
        geom_id = np.empty(nray, np.int32)
        dist = np.empty(nray)
        mujoco.mj_multiRay(
            model, data, pos, vec.reshape(-1), RAYCAST_GROUPS, 1, -1,
            geom_id, dist, None, nray, self._cutoff,
        )  # fmt: skip
        depth, geom_id = self._finish(dist, geom_id)
        return DepthImage(
            depth.reshape(self.shape), geom_id.reshape(self.shape), Pose(pos, mat), self.config
        )

    @staticmethod
    def bind(batch: mujoco.batch.Batch) -> None:
        """Register the site pose fields with ``batch``; call before its first forward/step.

        A derived field bound between calls is zero until the batch's next call.
        """
        batch.bind("site_xpos")
        batch.bind("site_xmat")

    def render_batch(self, batch: mujoco.batch.Batch, site_id: int | None = None) -> DepthBatch:
        """Cast one image per simulation of ``batch`` with ``Batch.ray``.

        Camera poses are the batch's bound ``site_xpos``/``site_xmat``, while ``Batch.ray``
        places the geoms at each simulation's current state: call ``batch.forward()`` or
        ``batch.step(stage=mujoco.mjtStage.mjSTAGE_POS)`` first (a plain ``step()`` leaves
        the site poses one substep behind the geoms), having called :meth:`bind` before.

        Args:
            batch: the simulations; its model must be the one the camera was made for.
            site_id: the site to cast from; None for the camera's own site.

        Returns:
            Depth and segmentation of every simulation, (nsim, H, W) each.
        """
        sid = self.site_id if site_id is None else site_id
        check_int("site_id", sid, 0, batch.model.nsite - 1)
        pos = batch.bind("site_xpos")[:, sid]
        mat = batch.bind("site_xmat")[:, sid].reshape(-1, 3, 3)
        if not np.all(mat.any(axis=(1, 2))):
            raise RuntimeError(
                "site_xmat is zero: call DepthCamera.bind(batch) before the batch's "
                "forward()/step() and render after one"
            )
        vec = np.matmul(self._dirs, mat.transpose(0, 2, 1))  # (n, nray, 3)
        dist, geom_id = batch.ray(
            pos[:, None, :], vec, geomgroup=RAYCAST_GROUPS, flg_static=True, bodyexclude=-1
        )
        depth, geom_id = self._finish(dist, geom_id)
        n = dist.shape[0]
        return DepthBatch(depth.reshape(n, *self.shape), geom_id.reshape(n, *self.shape))

    def _finish(self, dist: np.ndarray, geom_id: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Turn ray lengths (-1: miss) into clipped, noisy z-depths and segmentation.

        Overwrites ``geom_id`` (the caller's fresh buffer) and returns it.
        """
        cfg = self.config
        depth = dist * self._zscale
        valid = geom_id >= 0
        valid &= depth >= cfg.near
        valid &= depth <= cfg.far
        if cfg.noise_std > 0.0:
            depth += cfg.noise_std * self._rng.standard_normal(depth.shape, dtype=np.float32)
            np.clip(depth, cfg.near, cfg.far, out=depth)
        if cfg.dropout > 0.0:
            valid &= self._rng.random(depth.shape, dtype=np.float32) >= cfg.dropout
        invalid = ~valid
        depth[invalid] = 0.0
        geom_id[invalid] = -1
        return depth.astype(np.float32), geom_id

    def _finish_at(
        self, dist: np.ndarray, geom_id: np.ndarray, pixels: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_finish` of one image (ray lengths and geom ids, (H * W,)) at ``pixels`` only.

        Returns those of ``pixels`` (flat indices) that are valid and their float32
        z-depths, equal to :meth:`_finish`'s there. It draws the whole image's noise (and
        dropout), so the generator advances exactly as in :meth:`_finish`; the rest is
        computed at ``pixels`` only (cheaper where they are few).
        """
        cfg = self.config
        depth = dist[pixels] * self._zscale[pixels]
        valid = geom_id[pixels] >= 0
        valid &= depth >= cfg.near
        valid &= depth <= cfg.far
        if cfg.noise_std > 0.0:
            noise = self._rng.standard_normal(dist.shape, dtype=np.float32)
            depth += cfg.noise_std * noise[pixels]
            # np.clip's value, without its Python-level overhead
            np.minimum(np.maximum(depth, cfg.near, out=depth), cfg.far, out=depth)
        if cfg.dropout > 0.0:
            valid &= self._rng.random(dist.shape, dtype=np.float32)[pixels] >= cfg.dropout
        return pixels[valid], depth[valid].astype(np.float32)

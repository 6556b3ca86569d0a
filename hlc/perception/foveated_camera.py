"""``FoveatedCamera``: a coarse depth image plus a zoomed window on the object.

A small object covers few pixels of a low-resolution image (~15 at 48x36 and 1 m), and
casting a high-resolution image costs rays where the object is not. This camera casts
the coarse image, finds the object's pixels by segmentation (geom ids, what a segmenter
gives a real robot) and, when they span a small box, casts that box again at ``zoom``
times the resolution per axis. The window can also be placed from points of earlier
frames (the caller's own accumulated cloud), so an object seen once stays tracked when
it shrinks below one coarse pixel. Nothing reads the simulator's object pose.
"""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np

from robots.conventions import RAYCAST_GROUPS
from robots.sensors import DepthCamera, DepthCameraConfig, Pose, camera_rays


class FoveatedCamera:
    """A :class:`DepthCamera` on a site with an object-centred high-resolution window."""

    def __init__(
        self,
        model: mujoco.MjModel,
        site: str,
        config: DepthCameraConfig,
        zoom: int,
        margin: int,
        window_rays: int,
    ) -> None:
        """Attach to ``site``.

        Args:
            model: the model holding the site.
            site: the camera site's name.
            config: the coarse image's resolution, optics and noise.
            zoom: largest window resolution factor per axis (1 disables the window).
            margin: coarse pixels added around the object's box on every side.
            window_rays: ray budget of the window: a box of ``a`` coarse pixels is cast
                at ``min(zoom, floor(sqrt(window_rays / a)))`` times the resolution, or
                not at all where that is 1 (the object already covers many pixels).
        """
        self.model = model
        self.camera = DepthCamera(model, site, config)
        self.config = config
        self.zoom, self.margin, self.window_rays = zoom, margin, window_rays
        optics = replace(config, seed=0)  # rays do not depend on the noise seed: shared cache
        self._coarse_rays = camera_rays(optics)
        self._fine_rays = {
            z: camera_rays(replace(optics, width=config.width * z, height=config.height * z))
            for z in range(1, zoom + 1)
        }
        self._rng = np.random.default_rng([config.seed, 1])
        self.rays = 0
        """Rays cast (coarse plus window) since the caller last zeroed it."""

    def points(
        self,
        data: mujoco.MjData,
        geom_ids: np.ndarray,
        base_pos: np.ndarray,
        base_mat: np.ndarray,
        prior: np.ndarray | None = None,
        acquire: bool = True,
    ) -> np.ndarray:
        """Return the object's points (n, 3) in [m] in the base frame seen this frame.

        Args:
            data: the simulation with kinematics computed.
            geom_ids: the object's geom ids (sorted int32).
            base_pos: base body world position from ``data`` (forward kinematics), (3,).
            base_mat: base body world rotation from ``data``, (3, 3).
            prior: earlier object points (m, 3) in the current base frame; they place
                the window too (where the coarse image misses the object).
            acquire: cast the coarse image. False only tracks: one window placed from
                ``prior`` alone (nothing where the prior projects outside the image).

        Adds the rays it casts to :attr:`rays` (the caller zeroes it).
        """
        site = self.camera.site_id
        pose = Pose(data.site_xpos[site].copy(), data.site_xmat[site].reshape(3, 3).copy())
        rot = base_mat.T @ pose.mat  # camera -> base
        trans = base_mat.T @ (pose.pos - base_pos)
        if not acquire:
            box = self._box(np.zeros((0, 0), bool), prior, rot, trans)
            if box is None:
                return np.zeros((0, 3))
            return self._window(data, pose, geom_ids, box, self._zoom(box)) @ rot.T + trans
        image = self.camera.render(self.model, data)
        self.rays += image.depth.size
        seen = np.isin(image.geom_id, geom_ids)
        box = self._box(seen, prior, rot, trans)
        if box is None:
            return np.zeros((0, 3))
        zoom = self._zoom(box)
        if zoom > 1:
            pts_cam = self._window(data, image.pose, geom_ids, box, zoom)
        else:
            pts_cam = self._coarse_rays[seen] * image.depth[seen][:, None].astype(np.float64)
        return pts_cam @ rot.T + trans

    def _zoom(self, box: tuple[int, int, int, int]) -> int:
        """Return the window zoom: the largest within ``zoom`` and the ray budget (>= 1)."""
        r0, r1, c0, c1 = box
        area = (r1 - r0) * (c1 - c0)
        return max(1, min(self.zoom, math.isqrt(self.window_rays // area)))

    def _box(
        self, seen: np.ndarray, prior: np.ndarray | None, rot: np.ndarray, trans: np.ndarray
    ) -> tuple[int, int, int, int] | None:
        """Coarse-pixel box (row0, row1, col0, col1) of the object, margin included."""
        rows, cols = np.nonzero(seen)
        if prior is not None and len(prior):
            pr, pc = self._project((prior - trans) @ rot)
            rows, cols = np.concatenate([rows, pr]), np.concatenate([cols, pc])
        if rows.size == 0:
            return None
        h, w, m = self.config.height, self.config.width, self.margin
        return (
            max(int(rows.min()) - m, 0),
            min(int(rows.max()) + 1 + m, h),
            max(int(cols.min()) - m, 0),
            min(int(cols.max()) + 1 + m, w),
        )

    def _project(self, pts_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Coarse pixel (row, col) of camera-frame points in front of it and in the image."""
        front = pts_cam[:, 2] < -self.config.near
        p = pts_cam[front]
        f = self.config.focal_length
        cols = np.floor(f * p[:, 0] / -p[:, 2] + 0.5 * self.config.width).astype(int)
        rows = np.floor(-f * p[:, 1] / -p[:, 2] + 0.5 * self.config.height).astype(int)
        inside = (rows >= 0) & (rows < self.config.height) & (cols >= 0)
        inside &= cols < self.config.width
        return rows[inside], cols[inside]

    def _window(
        self,
        data: mujoco.MjData,
        pose: Pose,
        geom_ids: np.ndarray,
        box: tuple[int, int, int, int],
        zoom: int,
    ) -> np.ndarray:
        """Cast the box at ``zoom`` x resolution; object points (n, 3) in the camera frame."""
        z, cfg = zoom, self.config
        r0, r1, c0, c1 = box
        rays = self._fine_rays[z][r0 * z : r1 * z, c0 * z : c1 * z].reshape(-1, 3)
        norm = np.linalg.norm(rays, axis=1)
        vec = (rays / norm[:, None]) @ pose.mat.T
        nray = len(rays)
        geom = np.empty(nray, np.int32)
        dist = np.empty(nray)
        cutoff = cfg.far * float(norm.max())
        mujoco.mj_multiRay(
            self.model, data, pose.pos, vec.reshape(-1), RAYCAST_GROUPS, 1, -1,
            geom, dist, None, nray, cutoff,
        )  # fmt: skip
        self.rays += nray
        depth = dist / norm
        keep = np.isin(geom, geom_ids) & (depth >= cfg.near) & (depth <= cfg.far)
        if cfg.dropout > 0.0:
            keep &= self._rng.random(nray) >= cfg.dropout
        depth = depth[keep]
        if cfg.noise_std > 0.0:
            depth = np.clip(depth + cfg.noise_std * self._rng.standard_normal(len(depth)),
                            cfg.near, cfg.far)  # fmt: skip
        return rays[keep] * depth[:, None]

"""``FoveatedCamera``: a coarse depth image plus a zoomed window on the object.

A small object covers few pixels of a low-resolution image (~15 at 48x36 and 1 m), and
casting a high-resolution image costs rays where the object is not. This camera casts
the coarse image, finds the object's pixels by segmentation (geom ids, what a segmenter
gives a real robot) and, when they span a small box, casts that box again at ``zoom``
times the resolution per axis. The window can also be placed from points of earlier
frames (the caller's own accumulated cloud), so an object seen once stays tracked when
it shrinks below one coarse pixel. Nothing reads the simulator's object pose.

Only the rays whose first hit is an object geom are used, so rays are cast in two passes
with the same answer for those rays: first against the moving geoms only (MuJoCo's
``flg_static=0``: the terrain's height field or hundreds of mesh tiles are most of a
full cast's cost), then, for the object rays that could pass below the top of the
static geoms (the terrain), against the world group including them, keeping the nearer
hit. On the training scenes that is 3-4x fewer ray-cast microseconds on rough terrain;
``tests/hlc/test_perception.py`` checks the points equal a single full cast's.
"""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np

from robots.conventions import GROUP_WORLD, RAYCAST_GROUPS
from robots.sensors import DepthCamera, DepthCameraConfig, DepthImage, Pose, camera_rays

#: The geom groups of the second pass (the static geoms are all in the world group).
_WORLD_GROUPS = np.zeros_like(RAYCAST_GROUPS)
_WORLD_GROUPS[GROUP_WORLD] = 1
#: Slack in [m] on the static geoms' top when deciding that a ray passes above them.
_TOP_SLACK = 1e-6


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
        norm = np.linalg.norm(self._coarse_rays.reshape(-1, 3), axis=1)
        self._coarse_cutoff = config.far * float(norm.max())  # as DepthCamera's own
        self._rng = np.random.default_rng([config.seed, 1])
        self.rays = 0
        """Rays cast (coarse plus window) since the caller last zeroed it."""
        group = np.clip(model.geom_group, 0, len(RAYCAST_GROUPS) - 1)
        cast = (RAYCAST_GROUPS[group] > 0) & (model.geom_group < len(RAYCAST_GROUPS))
        static = np.flatnonzero(cast & (model.body_weldid[model.geom_bodyid] == 0))
        self._static = static
        self.two_pass = bool(np.all(model.geom_group[static] == GROUP_WORLD))
        """Cast in two passes (see the module); False casts every ray against every geom."""
        self._static_top: float | None = None
        self._mask_key: bytes | None = None
        self._mask = np.zeros(model.ngeom + 1, bool)

    def _object_mask(self, geom_ids: np.ndarray) -> np.ndarray:
        """Lookup (ngeom + 1,): entry ``g + 1`` is whether geom ``g`` (-1: no hit) is the object.

        ``mask[geom + 1]`` is ``np.isin(geom, geom_ids)`` at about a seventh of its cost.
        """
        key = np.asarray(geom_ids, np.int64).tobytes()
        if key != self._mask_key:
            self._mask[:] = False
            self._mask[np.asarray(geom_ids, np.int64) + 1] = True
            self._mask_key = key
        return self._mask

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
        image = self._render(data, geom_ids)
        self.rays += image.depth.size
        seen = self._object_mask(geom_ids)[image.geom_id + 1]
        box = self._box(seen, prior, rot, trans)
        if box is None:
            return np.zeros((0, 3))
        zoom = self._zoom(box)
        if zoom > 1:
            pts_cam = self._window(data, image.pose, geom_ids, box, zoom)
        else:
            pts_cam = self._coarse_rays[seen] * image.depth[seen][:, None].astype(np.float64)
        return pts_cam @ rot.T + trans

    def _top(self, data: mujoco.MjData) -> float:
        """Highest point in [m] of the static ray-cast geoms (their world bounding boxes)."""
        if self._static_top is None:
            i = self._static
            if i.size == 0:
                self._static_top = -np.inf
            else:
                row = data.geom_xmat[i, 6:9]  # world z row of each geom's rotation
                aabb = self.model.geom_aabb[i]  # centre (3), half sizes (3), geom frame
                top = data.geom_xpos[i, 2] + (np.abs(row) * aabb[:, 3:]).sum(1)
                top += (row * aabb[:, :3]).sum(1)
                self._static_top = float(top.max())
        return self._static_top

    def _cast(
        self,
        data: mujoco.MjData,
        pos: np.ndarray,
        vec: np.ndarray,
        cutoff: float,
        geom_ids: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Cast unit rays ``vec`` (n, 3) from ``pos``; return hit geom ids and distances.

        Exactly a full ``mj_multiRay`` of :data:`RAYCAST_GROUPS` for every ray whose first
        hit is a geom of ``geom_ids``; other rays may report another geom (a robot part
        or a miss where the terrain is): callers use the object rays only.
        """
        n = len(vec)
        geom = np.empty(n, np.int32)
        dist = np.empty(n)
        flat = np.ascontiguousarray(vec).reshape(-1)
        m = self.model
        if not self.two_pass:
            mujoco.mj_multiRay(
                m, data, pos, flat, RAYCAST_GROUPS, 1, -1, geom, dist, None, n, cutoff
            )  # fmt: skip
            return geom, dist
        mujoco.mj_multiRay(m, data, pos, flat, RAYCAST_GROUPS, 0, -1, geom, dist, None, n, cutoff)
        obj = np.flatnonzero(self._object_mask(geom_ids)[geom + 1])
        if obj.size == 0:
            return geom, dist
        # a static geom can only come first where the ray passes below its top: the
        # segment's lowest point is one of its ends (the camera or the object hit)
        low = np.minimum(pos[2] + dist[obj] * vec[obj, 2], pos[2])
        obj = obj[low <= self._top(data) + _TOP_SLACK]
        k = obj.size
        if k:
            g2 = np.empty(k, np.int32)
            d2 = np.empty(k)
            sub = np.ascontiguousarray(vec[obj]).reshape(-1)
            mujoco.mj_multiRay(m, data, pos, sub, _WORLD_GROUPS, 1, -1, g2, d2, None, k, cutoff)
            # a full cast keeps the lowest geom id on a tie: the static geoms come first
            nearer = (g2 >= 0) & (d2 <= dist[obj])
            geom[obj[nearer]] = g2[nearer]
            dist[obj[nearer]] = d2[nearer]
        return geom, dist

    def _render(self, data: mujoco.MjData, geom_ids: np.ndarray) -> DepthImage:
        """Return the coarse image of :meth:`DepthCamera.render`, cast by :meth:`_cast`.

        The same noise draws and the same depth and segmentation at the object's pixels;
        elsewhere a pixel may show another geom than a full cast would (unused here).
        """
        cam = self.camera
        pos = data.site_xpos[cam.site_id].copy()
        mat = data.site_xmat[cam.site_id].reshape(3, 3).copy()
        if not mat.any():
            raise RuntimeError("site_xmat is zero: run mujoco.mj_forward(model, data) first")
        geom, dist = self._cast(data, pos, cam.directions @ mat.T, self._coarse_cutoff, geom_ids)
        depth, geom = cam._finish(dist, geom)  # the camera's own clipping, noise and rng
        return DepthImage(
            depth.reshape(cam.shape), geom.reshape(cam.shape), Pose(pos, mat), self.config
        )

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
        cutoff = cfg.far * float(norm.max())
        geom, dist = self._cast(data, pose.pos, vec, cutoff, geom_ids)
        self.rays += nray
        depth = dist / norm
        keep = self._object_mask(geom_ids)[geom + 1] & (depth >= cfg.near) & (depth <= cfg.far)
        if cfg.dropout > 0.0:
            keep &= self._rng.random(nray) >= cfg.dropout
        depth = depth[keep]
        if cfg.noise_std > 0.0:
            depth = np.clip(depth + cfg.noise_std * self._rng.standard_normal(len(depth)),
                            cfg.near, cfg.far)  # fmt: skip
        return rays[keep] * depth[:, None]

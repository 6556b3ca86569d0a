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

import functools
import math
from dataclasses import replace

import mujoco
import numpy as np

from robots.conventions import GROUP_WORLD, RAYCAST_GROUPS
from robots.sensors import DepthCamera, DepthCameraConfig, Pose, camera_rays

#: The geom groups of the second pass (the static geoms are all in the world group).
_WORLD_GROUPS = np.zeros_like(RAYCAST_GROUPS)
_WORLD_GROUPS[GROUP_WORLD] = 1
#: Slack in [m] on the static geoms' top when deciding that a ray passes above them.
_TOP_SLACK = 1e-6


@functools.lru_cache(maxsize=32)
def _unit_rays(config: DepthCameraConfig) -> tuple[np.ndarray, np.ndarray]:
    """Norms (H, W) and unit directions (H, W, 3) of :func:`camera_rays` ``(config)``.

    Read-only and shared, like the rays; a window's slice of them equals (bit for bit)
    the norm and direction computed from the slice of the rays.
    """
    rays = camera_rays(config)
    norm = np.linalg.norm(rays.reshape(-1, 3), axis=1)
    dirs = (rays.reshape(-1, 3) / norm[:, None]).reshape(rays.shape)
    norm = norm.reshape(rays.shape[:2])
    norm.flags.writeable = False
    dirs.flags.writeable = False
    return norm, dirs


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
        self._coarse_flat = self._coarse_rays.reshape(-1, 3)  # row-major pixel order
        fine = {z: replace(optics, width=config.width * z, height=config.height * z)
                for z in range(1, zoom + 1)}  # fmt: skip
        self._fine_rays = {z: camera_rays(c) for z, c in fine.items()}
        self._fine_unit = {z: _unit_rays(c) for z, c in fine.items()}
        # constants of :meth:`_project`
        self._focal = config.focal_length
        self._half_w, self._half_h = 0.5 * config.width, 0.5 * config.height
        self._neg_near = -config.near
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
        self._mask_key: tuple[np.dtype, bytes] | None = None
        self._mask = np.zeros(model.ngeom + 1, bool)

    def _object_mask(self, geom_ids: np.ndarray) -> np.ndarray:
        """Lookup (ngeom + 1,): entry ``g`` is whether geom ``g`` is the object.

        The last entry is always False, so ``mask[geom]`` also maps a miss (-1, which
        indexes the last entry) to False: it is ``np.isin(geom, geom_ids)`` at a fraction
        of its cost.
        """
        ids = geom_ids if isinstance(geom_ids, np.ndarray) else np.asarray(geom_ids, np.int64)
        key = (ids.dtype, ids.tobytes())  # no int64 copy per call (called ~5x a frame)
        if key != self._mask_key:
            self._mask[:] = False
            self._mask[np.asarray(ids, np.int64)] = True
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
            box = self._box(None, prior, rot, trans)
            if box is None:
                return np.zeros((0, 3))
            return self._window(data, pose, geom_ids, box, self._zoom(box)) @ rot.T + trans
        pixels, depth = self._coarse(data, geom_ids, pose)
        self.rays += len(self._coarse_flat)
        box = self._box(pixels, prior, rot, trans)
        if box is None:
            return np.zeros((0, 3))
        zoom = self._zoom(box)
        if zoom > 1:
            pts_cam = self._window(data, pose, geom_ids, box, zoom)
        else:
            pts_cam = self._coarse_flat.take(pixels, axis=0)  # take: faster than [pixels]
            pts_cam *= depth[:, None].astype(np.float64)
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
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cast unit rays ``vec`` (n, 3) from ``pos``; return hit geom ids and distances.

        Exactly a full ``mj_multiRay`` of :data:`RAYCAST_GROUPS` for every ray whose first
        hit is a geom of ``geom_ids``; other rays may report another geom (a robot part
        or a miss where the terrain is): callers use the object rays only. The third
        array holds the indices of those object rays, ascending.
        """
        n = len(vec)
        geom = np.empty(n, np.int32)
        dist = np.empty(n)
        flat = np.ascontiguousarray(vec).reshape(-1)
        m = self.model
        mask = self._object_mask(geom_ids)
        if not self.two_pass:
            mujoco.mj_multiRay(
                m, data, pos, flat, RAYCAST_GROUPS, 1, -1, geom, dist, None, n, cutoff
            )  # fmt: skip
            return geom, dist, mask[geom].nonzero()[0]
        mujoco.mj_multiRay(m, data, pos, flat, RAYCAST_GROUPS, 0, -1, geom, dist, None, n, cutoff)
        obj = mask[geom].nonzero()[0]
        if obj.size == 0:
            return geom, dist, obj
        # a static geom can only come first where the ray passes below its top: the
        # segment's lowest point is one of its ends (the camera or the object hit)
        top = self._top(data) + _TOP_SLACK
        low = obj if pos[2] <= top else obj[pos[2] + dist[obj] * vec[:, 2][obj] <= top]
        k = low.size
        if k:
            g2 = np.empty(k, np.int32)
            d2 = np.empty(k)
            sub = vec.take(low, axis=0).reshape(-1)
            mujoco.mj_multiRay(m, data, pos, sub, _WORLD_GROUPS, 1, -1, g2, d2, None, k, cutoff)
            # a full cast keeps the lowest geom id on a tie: the static geoms come first
            nearer = (g2 >= 0) & (d2 <= dist[low])
            if nearer.any():
                low = low[nearer]
                geom[low] = g2[nearer]
                dist[low] = d2[nearer]
                obj = mask[geom].nonzero()[0]
        return geom, dist, obj

    def _coarse(
        self, data: mujoco.MjData, geom_ids: np.ndarray, pose: Pose
    ) -> tuple[np.ndarray, np.ndarray]:
        """Cast the coarse image; return the object's valid pixels and their depth.

        The pixels are sorted flat (row-major) indices and the depths float32 in [m]: those
        of :meth:`DepthCamera.render`'s image at its pixels of the object, with the same
        noise draws (the camera's own clipping, noise and rng), cast by :meth:`_cast`.
        ``pose`` is the site's world pose in ``data`` (a copy of ``site_xpos``/``site_xmat``).
        """
        cam = self.camera
        if not pose.mat.any():
            raise RuntimeError("site_xmat is zero: run mujoco.mj_forward(model, data) first")
        vec = cam.directions @ pose.mat.T
        geom, dist, obj = self._cast(data, pose.pos, vec, self._coarse_cutoff, geom_ids)
        return cam._finish_at(dist, geom, obj)

    def _zoom(self, box: tuple[int, int, int, int]) -> int:
        """Return the window zoom: the largest within ``zoom`` and the ray budget (>= 1)."""
        r0, r1, c0, c1 = box
        area = (r1 - r0) * (c1 - c0)
        return max(1, min(self.zoom, math.isqrt(self.window_rays // area)))

    def _box(
        self,
        pixels: np.ndarray | None,
        prior: np.ndarray | None,
        rot: np.ndarray,
        trans: np.ndarray,
    ) -> tuple[int, int, int, int] | None:
        """Coarse-pixel box (row0, row1, col0, col1) of the object, margin included.

        It bounds the object's ``pixels`` of the coarse image (sorted flat indices; None:
        no image) and the pixels where ``prior`` (base frame) projects; None where there
        are neither.
        """
        h, w, m = self.config.height, self.config.width, self.margin
        box = None  # inclusive (row_min, row_max, col_min, col_max)
        if pixels is not None and pixels.size:
            cols = pixels % w  # sorted: the first and last pixel have the lowest, highest row
            box = (int(pixels[0]) // w, int(pixels[-1]) // w, int(cols.min()), int(cols.max()))
        if prior is not None and len(prior):
            seen = self._project((prior - trans) @ rot)
            if box is None:
                box = seen
            elif seen is not None:
                box = (
                    min(box[0], seen[0]),
                    max(box[1], seen[1]),
                    min(box[2], seen[2]),
                    max(box[3], seen[3]),
                )
        if box is None:
            return None
        r_lo, r_hi, c_lo, c_hi = box
        return max(r_lo - m, 0), min(r_hi + 1 + m, h), max(c_lo - m, 0), min(c_hi + 1 + m, w)

    def _project(self, pts_cam: np.ndarray) -> tuple[int, int, int, int] | None:
        """Bounds of the coarse pixels of camera-frame points in front of it and in the image.

        Returns the inclusive (row_min, row_max, col_min, col_max), or None where no point
        projects into the image.
        """
        x, y, z = pts_cam.T
        front = z < self._neg_near
        depth = -z[front]
        u = self._focal * x[front] / depth + self._half_w  # column, before the floor
        v = -self._focal * y[front] / depth + self._half_h  # row
        # floor(t) is in [0, n) exactly where t is (n an integer): bound first, floor last
        inside = (v >= 0.0) & (v < self.config.height) & (u >= 0.0) & (u < self.config.width)
        v = v[inside]
        if v.size == 0:
            return None
        u = u[inside]
        return math.floor(v.min()), math.floor(v.max()), math.floor(u.min()), math.floor(u.max())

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
        rows, cols = slice(r0 * z, r1 * z), slice(c0 * z, c1 * z)
        norms, dirs = self._fine_unit[z]  # precomputed norms and unit rays of the full image
        norm = norms[rows, cols].reshape(-1)
        vec = dirs[rows, cols].reshape(-1, 3) @ pose.mat.T
        nray = len(norm)
        cutoff = cfg.far * float(norm.max())
        _, dist, obj = self._cast(data, pose.pos, vec, cutoff, geom_ids)  # obj: rays used
        self.rays += nray
        depth = dist[obj] / norm[obj]
        keep = (depth >= cfg.near) & (depth <= cfg.far)
        if cfg.dropout > 0.0:
            keep &= self._rng.random(nray)[obj] >= cfg.dropout
        obj, depth = obj[keep], depth[keep]
        if cfg.noise_std > 0.0:
            depth += cfg.noise_std * self._rng.standard_normal(len(depth))
            # np.clip's value, without its Python-level overhead
            np.minimum(np.maximum(depth, cfg.near, out=depth), cfg.far, out=depth)
        pts = self._fine_rays[z][rows, cols].reshape(-1, 3).take(obj, axis=0)  # faster than [obj]
        pts *= depth[:, None]
        return pts

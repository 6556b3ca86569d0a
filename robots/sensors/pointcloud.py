"""Point clouds from depth images: back-projection and segmentation by geom id."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from robots.sensors.depth_camera import DepthCameraConfig, DepthImage, camera_rays
from robots.sensors.pose import from_frame, make_pose, to_frame


def backproject(
    image: DepthImage, mask: np.ndarray, config: DepthCameraConfig | None = None
) -> np.ndarray:
    """Back-project the valid pixels of ``mask`` into the camera frame.

    Args:
        image: the depth image.
        mask: (H, W) bool, the pixels to keep; invalid pixels (depth 0) are dropped.
        config: the intrinsics to use; None for the image's own configuration.

    Returns:
        (N, 3) points in the camera frame in [m], in row-major pixel order.

    Raises:
        ValueError: if ``mask`` is not a bool array of the image's shape, or ``config``
            has another resolution.
    """
    config = image.config if config is None else config
    shape = (config.height, config.width)
    if image.depth.shape != shape:
        raise ValueError(f"config must match the image's shape {image.depth.shape}; got {shape}")
    mask = np.asarray(mask)
    if mask.dtype != np.bool_ or mask.shape != shape:
        raise ValueError(
            f"mask must be a bool array of shape {shape}; got {mask.dtype} {mask.shape}"
        )
    keep = mask & (image.depth > 0.0)
    return camera_rays(config)[keep] * image.depth[keep][:, None].astype(np.float64)


def object_point_cloud(
    image: DepthImage,
    object_geom_ids: Iterable[int],
    base_pos: np.ndarray,
    base_mat: np.ndarray,
) -> np.ndarray:
    """Back-project the pixels that see the object's geoms into the robot's base frame.

    Args:
        image: the depth image (with its segmentation and camera pose).
        object_geom_ids: the object's geom ids (at least one).
        base_pos: the base body's world position in [m], (3,) (``data.xpos[base]``).
        base_mat: the base body's world rotation, (3, 3) or (9,) (``data.xmat[base]``).

    Returns:
        (N, 3) points in the base frame in [m]; N = 0 if the object is not in view.
    """
    ids = np.fromiter(object_geom_ids, dtype=np.int64)
    if ids.size == 0 or np.any(ids < 0):
        raise ValueError(f"object_geom_ids must be one or more ids >= 0; got {ids.tolist()}")
    base = make_pose(base_pos, base_mat, pos_name="base_pos", mat_name="base_mat")
    points_cam = backproject(image, np.isin(image.geom_id, ids))
    return to_frame(from_frame(points_cam, image.pose), base)

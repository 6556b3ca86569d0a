"""Simulated sensors: ray-cast depth cameras (no OpenGL) and their point clouds."""

from robots.sensors.depth_camera import (
    DepthBatch,
    DepthCamera,
    DepthCameraConfig,
    DepthImage,
    camera_rays,
)
from robots.sensors.pointcloud import backproject, object_point_cloud
from robots.sensors.pose import Pose, from_frame, make_pose, to_frame

__all__ = [
    "DepthBatch",
    "DepthCamera",
    "DepthCameraConfig",
    "DepthImage",
    "Pose",
    "backproject",
    "camera_rays",
    "from_frame",
    "make_pose",
    "object_point_cloud",
    "to_frame",
]

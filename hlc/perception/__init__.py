"""Perception: the frozen shape encoder and its latents (teacher), the object cloud (student)."""

from hlc.perception.encoder_io import DEFAULT_ENCODER_PATH, load_shape_encoder
from hlc.perception.foveated_camera import FoveatedCamera
from hlc.perception.latent_cache import ShapeLatentCache, canonical_cloud
from hlc.perception.object_cloud import ObjectCloudConfig, ObjectCloudSensor
from hlc.perception.sampling import ball_query, farthest_point_sample, gather_points
from hlc.perception.shape_encoder import ShapeEncoder, ShapeEncoderConfig

__all__ = [
    "DEFAULT_ENCODER_PATH",
    "FoveatedCamera",
    "ObjectCloudConfig",
    "ObjectCloudSensor",
    "ShapeEncoder",
    "ShapeEncoderConfig",
    "ShapeLatentCache",
    "ball_query",
    "canonical_cloud",
    "farthest_point_sample",
    "gather_points",
    "load_shape_encoder",
]

"""Images: silhouettes of projected surfaces, and (later) masks, edges and distance maps."""

from pfmocap.vision.raster import intersection_over_union, rasterise

__all__ = ["intersection_over_union", "rasterise"]

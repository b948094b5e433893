"""Images: one frame's observation (masks, edges, keypoints), silhouettes of projected
surfaces, the person segmenter, background plates, the visual hull and 2D keypoints."""

from pfmocap._faces import lazy_face

__all__, __getattr__, __dir__ = lazy_face(__name__, {
    "observation": ("Observation", "observe"),
    "raster": ("intersection_over_union", "rasterise"),
    "keypoints": ("SessionKeypoints", "detect_keypoints", "read_keypoints"),
    "segmenter": ("PersonSegmenter",),
})

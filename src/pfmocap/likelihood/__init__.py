"""Observation models: the batched log-likelihood of poses given one frame's observation.

pfmocap's silhouette and edge likelihood on a body's ring chain, the mesh's (for the
initialiser's polish), PARSEC bodytrack's on its primitive model, and the 2D keypoints'
term added to any of them.
"""

from pfmocap._faces import lazy_face

__all__, __getattr__, __dir__ = lazy_face(__name__, {
    "protocol": ("KINDS", "TRACKING_LEVEL", "Likelihood", "PoseLikelihood",
                 "tracking_likelihood"),
    "silhouette_edge": ("SilhouetteEdgeLikelihood", "SilhouetteEdgeSettings"),
    "mesh": ("MeshLikelihood",),
    "bodytrack": ("BodytrackLikelihood",),
    "keypoints": ("KeypointSettings", "KeypointTerm", "WithKeypoints"),
})

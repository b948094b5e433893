"""Pictures of a result: overlays of the tracked model on the cameras, plots, and the
self-contained report.html."""

from pfmocap._faces import lazy_face

__all__, __getattr__, __dir__ = lazy_face(__name__, {
    "page": ("write_result_report",),
    "pictures": ("render_pictures",),
    "overlay": ("overlay_frame",),
    "plots": ("plot_diagnostics", "plot_mask_iou"),
})

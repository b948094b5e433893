"""Reading and writing files: sessions, calibrations, motion capture, subjects, results,
exports.

Every writer goes through :func:`pfmocap.files.atomic_output` (a temporary name, renamed
when whole).
"""

from pfmocap._faces import lazy_face

__all__, __getattr__, __dir__ = lazy_face(__name__, {
    "session": ("Session", "load_session"),
    "recording": ("import_recording",),
    "calibration": ("convert_calibration", "read_calibration", "read_calibration_toml",
                    "write_calibration_toml"),
    "bvh": ("BvhClip", "read_bvh", "write_bvh"),
    "subject": ("read_subject", "write_subject"),
    "results": ("SavedResult", "read_result", "write_result"),
    "exports": ("FORMATS", "export"),
})

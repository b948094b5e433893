"""OpenCap calibrations (``cameraIntrinsicsExtrinsics.pickle``, one per camera), read safely.

Each file is a pickled dict of numpy arrays: ``intrinsicMat`` (3×3), ``distortion`` (1×5,
OpenCV's k1, k2, p1, p2, k3), ``rotation`` (3×3, world → camera), ``translation`` (3×1, mm) and
``imageSize`` ([height, width]). The files are read by an unpickler that rebuilds numpy arrays
and nothing else, so a calibration file cannot run code.

OpenCap's world is its vertical checkerboard's frame (x along the board, y down it, z into it);
the rig is turned into pfmocap's z-up world as Pose2Sim's converter does: X = W X_board with
W = Rz(π) Rx(-π/2), i.e. (x, y, z) → (-x, -z, -y), so R ← R Wᵀ and t stays.
"""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import numpy as np

from pfmocap.errors import InputError
from pfmocap.geometry.camera import Camera, CameraRig
from pfmocap.io.calibration_fields import array_field, checked_camera, finite_field, natural_order

OPENCAP_FILE = "cameraIntrinsicsExtrinsics.pickle"
BOARD_TO_WORLD = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, -1.0, 0.0]])
_RECONSTRUCT = np.array(0).__reduce__()[0]  # numpy's array-rebuilding function
_ALLOWED = {("numpy.core.multiarray", "_reconstruct"): _RECONSTRUCT,
            ("numpy._core.multiarray", "_reconstruct"): _RECONSTRUCT,
            ("numpy", "ndarray"): np.ndarray, ("numpy", "dtype"): np.dtype}


class ArrayUnpickler(pickle.Unpickler):
    """An unpickler of plain containers and numpy arrays that refuses every other global."""

    where = "pickle"

    def find_class(self, module: str, name: str):
        """numpy's array-reconstruction globals only; anything else is an InputError."""
        if (module, name) in _ALLOWED:
            return _ALLOWED[(module, name)]
        raise InputError(f"{self.where}: refuses to load {module}.{name} (a calibration pickle "
                         "holds numpy arrays only)")


def load_array_pickle(path: str | os.PathLike):
    """The object of a pickle that holds only containers and numpy arrays."""
    path = Path(path)
    try:
        with path.open("rb") as stream:
            unpickler = ArrayUnpickler(stream)
            unpickler.where = str(path)
            return unpickler.load()
    except FileNotFoundError:
        raise InputError(f"{path}: no such calibration file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, not an OpenCap pickle") from None
    except InputError:
        raise
    except OSError as error:
        raise InputError(f"{path}: cannot be read ({error.strerror or error})") from None
    except Exception as error:  # a damaged pickle raises almost anything
        raise InputError(f"{path}: not a readable pickle ({type(error).__name__}: "
                         f"{error})") from None


def _name(path: Path) -> str:
    return path.parent.name if path.name == OPENCAP_FILE else path.stem


def read_opencap_camera(path: str | os.PathLike, name: str | None = None) -> Camera:
    """One OpenCap ``cameraIntrinsicsExtrinsics.pickle``, in pfmocap's z-up world (metres);
    named by its folder (``Cam0`` …), or by the file's stem when it has another name."""
    path = Path(path)
    name = name or _name(path)
    where = f"{path}: camera {name!r}"
    data = load_array_pickle(path)
    if not isinstance(data, dict):
        raise InputError(f"{where}: expected a dict of arrays, got {type(data).__name__}")
    missing = [k for k in ("intrinsicMat", "distortion", "rotation", "translation",
                           "imageSize") if k not in data]
    if missing:
        raise InputError(f"{where}: missing {', '.join(missing)}")
    K = array_field(data["intrinsicMat"], (3, 3), where, "intrinsicMat")
    distortion = finite_field(np.ravel(data["distortion"]), where, "distortion")
    R = array_field(data["rotation"], (3, 3), where, "rotation")
    t = array_field(data["translation"], (3,), where, "translation") / 1000.0
    height, width = array_field(data["imageSize"], (2,), where, "imageSize")
    if height != int(height) or width != int(width):
        raise InputError(f"{where}: imageSize must be whole pixels, got {[height, width]}")
    return checked_camera(where, name, size=(int(width), int(height)), K=K,
                          distortion=distortion, R=R @ BOARD_TO_WORLD.T, t=t)


def read_opencap(path: str | os.PathLike) -> CameraRig:
    """An OpenCap calibration: one ``.pickle`` file, or a folder of them (``*.pickle`` or
    ``Cam*/cameraIntrinsicsExtrinsics.pickle``), cameras in natural order of their names."""
    path = Path(path)
    if not path.is_dir():
        return CameraRig([read_opencap_camera(path)])
    files = sorted(path.glob("*.pickle")) or sorted(path.glob(f"*/{OPENCAP_FILE}"))
    if not files:
        raise InputError(f"{path}: no OpenCap calibration (*.pickle or */{OPENCAP_FILE})")
    cameras = sorted((read_opencap_camera(f) for f in files), key=lambda c: natural_order(c.name))
    try:
        return CameraRig(cameras)
    except InputError as error:
        raise InputError(f"{path}: {error}") from None



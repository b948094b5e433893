"""The README's OpenSim picture: the scaled model after IK at one frame — its bones (each
joint's parent and child frames joined) and its markers — with the markers it was fitted
to, seen from the front and the side of its pelvis (matplotlib).

    python tools/opensim_picture.py OSIM_DIR --frame 50 --out PNG

OSIM_DIR is what ``pfmocap opensim`` wrote (model_scaled.osim, ik.mot, markers.trc).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pfmocap.osim.kinematics import read_storage  # noqa: E402
from pfmocap.osim.model import marker_positions, quiet_stdout, require_opensim  # noqa: E402


def posed(folder: Path, frame: int):
    """The model in the IK's pose of ``frame``: its bones' segments and markers (ground)."""
    osim = require_opensim()
    with quiet_stdout():
        model = osim.Model(str(folder / "model_scaled.osim"))
        state = model.initSystem()
    motion = read_storage(folder / "ik.mot")
    coordinates = model.getCoordinateSet()
    for k in range(coordinates.getSize()):
        coordinate = coordinates.get(k)
        value = motion[coordinate.getName()][frame]
        rotational = coordinate.getMotionType() == osim.Coordinate.Rotational
        coordinate.setValue(state, np.radians(value) if rotational else value, False)
    model.realizePosition(state)
    heading = np.radians(motion["pelvis_rotation"][frame])  # about Y: seen from the pelvis
    c, s = np.cos(heading), np.sin(heading)
    turn = np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])
    origin = model.getBodySet().get("pelvis").getPositionInGround(state).to_numpy()
    bones = []
    for joint in model.getJointSet():
        if joint.getParentFrame().findBaseFrame().getName() == "ground":
            continue
        bones.append((joint.getParentFrame().findBaseFrame().getPositionInGround(state)
                      .to_numpy(), joint.getChildFrame().getPositionInGround(state).to_numpy()))

    def facing(point: np.ndarray) -> np.ndarray:
        return turn @ (point - origin) + [0.0, origin[1], 0.0]  # R_y(heading)ᵀ

    bones = [(facing(a), facing(b)) for a, b in bones]
    return bones, {n: facing(p) for n, p in marker_positions(model, state).items()}, facing


def fitted_markers(folder: Path, frame: int) -> dict[str, np.ndarray]:
    lines = (folder / "markers.trc").read_text().splitlines()
    names = [n for n in lines[3].split("\t")[2:] if n]
    values = np.array(lines[6 + frame].split("\t")[2:], dtype=float).reshape(-1, 3)
    return dict(zip(names, values, strict=True))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder")
    parser.add_argument("--frame", type=int, default=0)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    folder = Path(args.folder)
    bones, modelled, facing = posed(folder, args.frame)
    fitted = {n: facing(p) for n, p in fitted_markers(folder, args.frame).items()}
    figure, axes = plt.subplots(1, 2, figsize=(7, 5), sharey=True)
    for axis, (k, title) in zip(axes, ((2, "front (Z: the subject's right)"),
                                       (0, "side (X: forward)")), strict=True):
        for start, end in bones:
            axis.plot([start[k], end[k]], [start[1], end[1]], color="0.3", lw=2)
        both = [n for n in fitted if n in modelled]
        axis.scatter([modelled[n][k] for n in both], [modelled[n][1] for n in both], s=18,
                     color="tab:blue", label="model's markers", zorder=3)
        axis.scatter([fitted[n][k] for n in both], [fitted[n][1] for n in both], s=40,
                     facecolors="none", edgecolors="tab:orange", label="pfmocap's markers",
                     zorder=4)
        axis.set_title(title)
        axis.set_aspect("equal")
        axis.set_xlabel("m")
    axes[0].set_ylabel("Y up (m)")
    axes[0].legend(loc="lower left", fontsize=8)
    figure.suptitle(f"OpenSim after IK, frame {args.frame}")
    figure.tight_layout()
    figure.savefig(args.out, dpi=100)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

"""`pfmocap masks`: a session's masks by each method — against a synthetic session's exact
silhouettes with a bystander only one camera sees, and against the reference masks of
Pose2Sim's demo footage."""

import re
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from pfmocap.cli import main
from pfmocap.errors import InputError
from pfmocap.io.session import load_session
from pfmocap.masks import keep_agreed, make_masks
from pfmocap.synth.generate import truth_silhouettes
from pfmocap.vision.raster import intersection_over_union

REFERENCE = Path(__file__).resolve().parents[1] / "benchmarks" / "data" / "pose2sim_demo_masks"


@pytest.fixture
def with_bystander(synthetic_session, tmp_path):
    """A copy of a synthetic session without masks or plates, a grey blob (a bystander)
    wandering through camera 1's frames alone."""
    source = synthetic_session(frames=slice(200, 800), fps=3, noise="clean", seed=1)  # 5 s walking
    path = tmp_path / "session"
    shutil.copytree(source.path, path)
    shutil.rmtree(path / "masks")
    shutil.rmtree(path / "background")
    session = load_session(path)
    folder = path / "frames" / session.cameras.names[0]
    for k, image in enumerate(sorted(folder.glob("*.png"))):
        picture = cv2.imread(str(image))
        cv2.circle(picture, (60 + 30 * k, 70), 22, (200, 40, 200), -1)
        cv2.imwrite(str(image), picture)
    return load_session(path), source


def test_the_background_method_and_the_cameras_agreement(with_bystander):
    session, original = with_bystander
    report = make_masks(session, "background", progress=False)
    assert report.plate_known["cam1"] > 0.8
    session = load_session(session.path)
    blob = np.zeros((session.cameras[0].size[1], session.cameras[0].size[0]), bool)
    for t in range(session.n_frames):
        exact = truth_silhouettes(original, t)
        for c in range(len(session.cameras)):
            assert intersection_over_union(session.mask(t, c), exact[c]) > 0.85, (t, c)
        blob[:] = False
        cv2.circle(blob.view(np.uint8), (60 + 30 * t, 70), 22, 1, -1)
        assert not (session.mask(t, 0) & blob & ~exact[0]).any()  # the bystander is gone
    assert report.dropped_parts["cam1"] >= session.n_frames // 2
    with pytest.raises(InputError, match="already exists"):
        make_masks(session, "background", progress=False)
    with pytest.raises(InputError, match="unknown mask method"):
        make_masks(session, "magic", overwrite=True, progress=False)


def test_a_camera_without_anybody_is_an_error(with_bystander):
    session, _ = with_bystander
    for image in (session.path / "frames" / "cam2").glob("*.png"):
        cv2.imwrite(str(image), cv2.imread(str(session.path / "frames" / "cam2" /
                                                "000000.png")) * 0 + 128)
    session = load_session(session.path)
    with pytest.raises(InputError, match="no person found in any of the 3 frames of camera "
                                         "cam2"):
        make_masks(session, "background", progress=False, frames=range(3))
    assert not (session.path / "masks").exists()
    assert not (session.path / "masks.partial").exists()


def test_keep_agreed_drops_the_parts_outside_the_hull():
    mask = np.zeros((80, 80), bool)
    mask[10:30, 10:30] = True  # backed by the hull
    mask[50:70, 50:70] = True  # not
    hull = np.zeros((10, 10), bool)
    hull[1:4, 1:4] = True
    kept, dropped = keep_agreed(mask, hull)
    assert dropped == 1 and kept[10:30, 10:30].all() and not kept[50:70, 50:70].any()


def reference_masks():
    found = {}
    for path in sorted(REFERENCE.glob("cam*/*.png")):
        found[(path.parent.name, int(re.findall(r"\d+", path.stem)[-1]))] = (
            cv2.imread(str(path), cv2.IMREAD_GRAYSCALE) > 127)
    return found


def test_the_demo_footage(shared_data, tmp_path, capsys):
    demo = shared_data / "real" / "pose2sim-demo"
    out = tmp_path / "demo"
    assert main(["import", str(demo), "--out", str(out), "--frames", "0:19"]) == 0
    printed = capsys.readouterr().out
    assert "by segmenter" in printed and "EMPTY" not in printed
    session = load_session(out)
    reference = reference_masks()
    far = {}
    for (name, number), expected in reference.items():
        if number >= session.n_frames:
            continue
        mask = session.mask(number, name)
        assert intersection_over_union(mask, expected) > 0.85, (name, number)
        far = cv2.distanceTransform((~expected).astype(np.uint8), cv2.DIST_L2, 5) > 40
        assert np.count_nonzero(mask & far) < 200, (name, number)  # no bystander, no ghost
    # the segmenter's landmarks come with its masks: the joints' keypoints lie on the
    # subject (inside the reference mask, widened by 15 px)
    from pfmocap.vision.keypoints import JOINT_LANDMARKS

    keypoints = session.keypoints
    assert keypoints is not None and keypoints.points.shape == (19, 4, 33, 3)
    inside, seen = 0, 0
    for (name, number), expected in reference.items():
        if number >= session.n_frames:
            continue
        widened = cv2.dilate(expected.astype(np.uint8), np.ones((31, 31), np.uint8)) > 0
        points = keypoints.at(number)[session.cameras.names.index(name)]
        for landmark in JOINT_LANDMARKS.values():
            x, y, visibility = points[landmark]
            if visibility >= 0.5:
                seen += 1
                row = min(max(int(round(y)), 0), widened.shape[0] - 1)
                column = min(max(int(round(x)), 0), widened.shape[1] - 1)
                inside += bool(widened[row, column])
    assert seen >= 0.8 * 12 * sum(n < session.n_frames for _, n in reference)
    assert inside >= 0.97 * seen, (inside, seen)

"""The person segmenter: its geometry against hand-worked cases, and a real frame of the demo."""

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from pfmocap.errors import InputError
from pfmocap.vision.segmenter import (
    Detection,
    PersonSegmenter,
    Roi,
    choose_detection,
    crop,
    decode_detections,
    frame_roi,
    roi_from_box,
    roi_from_keypoints,
    ssd_anchors,
    tile_rois,
    to_crop,
    to_image,
    uncrop,
    weighted_nms,
)

from ..conftest import SHARED_DATA

DEMO = SHARED_DATA / "real" / "pose2sim-demo" / "videos"
REFERENCE = Path(__file__).parents[2] / "benchmarks" / "data" / "pose2sim_demo_masks"


@pytest.fixture(scope="module")
def segmenter():
    return PersonSegmenter()


def test_anchors_count_and_positions():
    anchors = ssd_anchors(224, (8, 16, 32, 32, 32))
    assert anchors.shape == (28 * 28 * 2 + 14 * 14 * 2 + 7 * 7 * 6, 2) == (2254, 2)
    np.testing.assert_allclose(anchors[:2], [[0.5 / 28, 0.5 / 28]] * 2)
    np.testing.assert_allclose(anchors[2], [1.5 / 28, 0.5 / 28])  # x runs fastest
    np.testing.assert_allclose(anchors[56], [0.5 / 28, 1.5 / 28])  # then the next row
    np.testing.assert_allclose(anchors[1568:1570], [[0.5 / 14, 0.5 / 14]] * 2)
    stride32 = anchors[1568 + 392:]
    np.testing.assert_allclose(stride32[:6], [[0.5 / 7, 0.5 / 7]] * 6)  # 3 layers × 2
    np.testing.assert_allclose(stride32[-1], [6.5 / 7, 6.5 / 7])


def test_decoding_adds_offsets_to_anchors():
    anchors = np.array([[0.25, 0.5], [0.75, 0.75]])
    raw = np.zeros((2, 12))
    raw[0, :4] = [22.4, -22.4, 44.8, 89.6]  # centre +0.1, −0.1; w 0.2, h 0.4 of 224
    raw[0, 4:6] = [0.0, 44.8]  # keypoint 0 at the anchor, 0.2 lower
    scores, boxes, keypoints = decode_detections(raw, np.array([3.0, -3.0]), anchors, 224, 0.5)
    assert scores.shape == (1,) and scores[0] == pytest.approx(1 / (1 + math.exp(-3)))
    np.testing.assert_allclose(boxes[0], [0.25, 0.2, 0.45, 0.6])
    np.testing.assert_allclose(keypoints[0, 0], [0.25, 0.7])
    np.testing.assert_allclose(keypoints[0, 1], [0.25, 0.5])
    assert keypoints.shape == (1, 4, 2)


def test_weighted_nms_merges_overlaps_and_keeps_the_rest():
    boxes = np.array([[0.0, 0.0, 1.0, 1.0], [0.1, 0.0, 1.1, 1.0], [3.0, 3.0, 4.0, 4.0]])
    keypoints = np.array([[[0.0, 0.0]], [[1.0, 1.0]], [[5.0, 5.0]]])
    scores = np.array([0.6, 0.9, 0.7])
    s, b, k = weighted_nms(scores, boxes, keypoints, 0.3)
    np.testing.assert_allclose(s, [0.9, 0.7])
    np.testing.assert_allclose(b[0], [0.06, 0.0, 1.06, 1.0])  # (0.9·0.1 + 0.6·0) / 1.5
    np.testing.assert_allclose(k[0, 0], [0.6, 0.6])
    np.testing.assert_allclose(b[1], boxes[2])


@pytest.mark.parametrize(("point", "angle"), [
    ((500.0, 600.0), 0.0),  # body circle point straight above the hips: upright
    ((900.0, 1000.0), math.pi / 2),  # to the right: the ROI's up turns to +x
    ((100.0, 1000.0), -math.pi / 2),
    ((500.0 + 200 * math.sqrt(2), 1000.0 - 200 * math.sqrt(2)), math.pi / 4),
])
def test_roi_from_two_keypoints(point, angle):
    roi = roi_from_keypoints(np.array([500.0, 1000.0]), np.array(point), 1.25)
    assert (roi.cx, roi.cy) == (500.0, 1000.0)
    assert roi.size == pytest.approx(2 * 400 * 1.25)
    assert roi.angle == pytest.approx(angle)
    # the crop's top-centre lies from the hips towards the body-circle point
    top = to_image(np.array([128.0, 0.0]), roi, 256)
    direction = (top - [500.0, 1000.0]) / (roi.size / 2)
    np.testing.assert_allclose(direction, (np.array(point) - [500.0, 1000.0]) / 400, atol=1e-9)


def test_crop_and_back_projection_round_trip_on_a_portrait_frame():
    h, w = 1920, 1080
    roi = Roi(400.0, 900.0, 1300.0, 0.3)
    points = np.array([[10.0, 20.0], [400.0, 900.0], [1000.0, 1500.0]])
    np.testing.assert_allclose(to_image(to_crop(points, roi, 256), roi, 256), points)
    np.testing.assert_allclose(to_image(np.array([128.0, 128.0]), roi, 256), [400.0, 900.0])
    corners = roi.corners()
    assert np.linalg.norm(corners[1] - corners[0]) == pytest.approx(1300.0)
    # crop of coordinate ramps: crop pixel (u, v) samples image point to_image(u+½, v+½)
    # (to OpenCV's 1/32-pixel interpolation steps, of the 3.4× smaller picture with antialias)
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    for antialias, tolerance in ((False, 0.04), (True, 0.15)):
        ramp_x = crop(xs, roi, 256, antialias=antialias)
        ramp_y = crop(ys, roi, 256, antialias=antialias)
        u, v = np.meshgrid(np.arange(256.0), np.arange(256.0))
        expected = to_image(np.stack([u + 0.5, v + 0.5], -1), roi, 256)
        inside = ((expected[..., 0] > 10) & (expected[..., 0] < w - 11)
                  & (expected[..., 1] > 10) & (expected[..., 1] < h - 11))
        assert inside.mean() > 0.5
        np.testing.assert_allclose(ramp_x[inside], expected[..., 0][inside], atol=tolerance)
        np.testing.assert_allclose(ramp_y[inside], expected[..., 1][inside], atol=tolerance)
    # back-projection: ones over the crop cover the ROI's square (clipped by the frame)
    ones = uncrop(np.ones((256, 256), np.float32), roi, h, w)
    square = np.zeros((h, w), np.uint8)
    cv2.fillConvexPoly(square, np.round(corners).astype(np.int32), 1)
    agree = ((ones > 0.5) == square.astype(bool)).mean()
    assert agree > 0.998 and ones.dtype == np.float32 and ones.shape == (h, w)
    # and a map over the crop comes back at the same image points
    blob = np.zeros((256, 256), np.float32)
    blob[60:70, 180:190] = 1.0
    back = uncrop(blob, roi, h, w)
    centre = np.argwhere(back > 0.5).mean(axis=0)[::-1]
    np.testing.assert_allclose(centre, to_image(np.array([185.0, 65.0]), roi, 256), atol=1.0)


def test_frame_roi_letterboxes_the_longer_side_and_tiles_cover():
    roi = frame_roi(1920, 1080)
    assert roi.size == 1920 and roi.angle == 0.0
    np.testing.assert_allclose(to_image(np.array([[0.0, 0.0], [224.0, 224.0]]), roi, 224),
                               [[-420.5, -0.5], [1499.5, 1919.5]])
    tiles = tile_rois(1920, 1080)
    assert len(tiles) == 2 * 3  # 648-px tiles: ceil(1080 / 648) × ceil(1920 / 648)
    x0 = min(t.bounds()[0] for t in tiles)
    y1 = max(t.bounds()[3] for t in tiles)
    assert x0 == pytest.approx(-0.5) and y1 == pytest.approx(1919.5)
    box = roi_from_box((100, 200, 300, 800))
    assert (box.cx, box.cy, box.size, box.angle) == (200.0, 500.0, 750.0, 0.0)


def _detection(score, cx, cy, size):
    return Detection(score, np.zeros(4), np.zeros((4, 2)), Roi(cx, cy, size))


def test_choose_detection_prefers_the_large_central_one_or_the_hint():
    people = [_detection(0.9, 60.0, 500.0, 600.0), _detection(0.8, 500.0, 900.0, 1100.0)]
    assert choose_detection(people, 1920, 1080) == 1
    assert choose_detection(people, 1920, 1080, hint=(0.0, 300.0, 200.0, 800.0)) == 0
    assert choose_detection([], 1920, 1080) is None


def test_bad_pictures_raise_input_errors(segmenter):
    with pytest.raises(InputError, match="dtype"):
        segmenter.segment(np.zeros((100, 100, 3), np.float32))
    with pytest.raises(InputError, match="shape"):
        segmenter.segment(np.zeros((0, 100, 3), np.uint8))
    with pytest.raises(InputError, match="roi"):
        segmenter.segment(np.zeros((100, 100, 3), np.uint8), roi=(50, 50, 10, 10))
    with pytest.raises(InputError, match="method"):
        PersonSegmenter(method="grabcut")


def test_an_empty_scene_has_no_person(segmenter):
    segmenter.reset()
    mask, landmarks = segmenter.segment(np.full((480, 640, 3), 128, np.uint8))
    assert landmarks is None and mask.shape == (480, 640) and not mask.any()


def _demo_frames(camera: int, count: int) -> list[np.ndarray]:
    path = DEMO / f"cam{camera:02d}.mp4"
    video = cv2.VideoCapture(str(path))
    frames = []
    while len(frames) < count:
        ok, frame = video.read()
        if not ok:
            break
        frames.append(frame)
    return frames


def _reference_mask(camera: int, frame: int) -> np.ndarray | None:
    path = REFERENCE / f"cam{camera:02d}" / f"{frame:06d}.png"
    return cv2.imread(str(path), cv2.IMREAD_GRAYSCALE) > 127 if path.is_file() else None


def test_a_demo_frame_is_segmented_and_tracked():
    frames = _demo_frames(1, 10)
    segmenter = PersonSegmenter()
    for frame in frames[:-1]:
        probability, landmarks = segmenter.segment(frame)
        assert probability.shape == frame.shape[:2] and probability.dtype == np.float32
        assert landmarks is not None and landmarks.shape == (33, 4)
    assert segmenter.detector_runs == 1  # tracked from the landmarks after the first frame
    mask = segmenter.person_mask(frames[-1])
    landmarks = segmenter.segment(frames[-1])[1]
    assert 0.03 < mask.mean() < 0.15, mask.mean()
    for joint in (11, 12, 23, 24):  # shoulders and hips
        x, y = np.round(landmarks[joint, :2]).astype(int)
        assert mask[y, x], joint
    reference = _reference_mask(1, len(frames) - 1)
    if reference is not None:  # the hand-made masks of benchmarks/data (IoU 0.91 here)
        assert (mask & reference).sum() / (mask | reference).sum() > 0.85
    # the same person in the picture turned on its side (a landscape frame)
    turned = np.ascontiguousarray(cv2.rotate(frames[-1], cv2.ROTATE_90_CLOCKWISE))
    segmenter.reset()
    mask_turned = segmenter.person_mask(turned)
    back = cv2.rotate(mask_turned.astype(np.uint8), cv2.ROTATE_90_COUNTERCLOCKWISE) > 0
    assert (back & mask).sum() / (back | mask).sum() > 0.8


def test_the_bystander_is_found_with_tiles_and_picked_by_a_hint():
    frame = _demo_frames(1, 1)[0]
    segmenter = PersonSegmenter()
    people = segmenter.detect(frame, tiles=True)
    assert len(people) >= 2
    h, w = frame.shape[:2]
    subject = people[choose_detection(people, h, w)]
    assert 250 < subject.roi.cx < 650 and subject.roi.size > 900
    bystander = min(people, key=lambda d: d.roi.cx)
    assert bystander.roi.cx < 200 and bystander.roi.size < 800
    mask = segmenter.person_mask(frame, roi=bystander.roi.bounds())
    assert mask[:, :250].sum() > 0.8 * mask.sum() > 0

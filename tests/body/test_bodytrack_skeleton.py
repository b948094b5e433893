"""The bodytrack skeleton against its reference composition and against the real camera frames."""

import numpy as np
import pytest

from pfmocap.body.primitive import read_body_shape
from pfmocap.body.skeletons import bodytrack, from_bodytrack_pose, to_bodytrack_pose
from pfmocap.errors import InputError
from pfmocap.io.bodytrack import read_pose_values

LENGTHS = np.array([578.6, 98.8, 424.8, 449.1, 0, 113.0, 393.6, 464.7, 0, 241.3, 205.7, 220.3,
                    0, 176.9, 243.3, 247.9, 0, 268.0])


def _rot(axis, angle):
    c, s = np.cos(angle), np.sin(angle)
    return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def _h(R=None, t=(0.0, 0.0, 0.0)):
    H = np.eye(4)
    H[:3, :3] = np.eye(3) if R is None else R
    H[:3, 3] = t
    return H


def reference_joints(a, L):
    """bodytrack's chain written out as its BodyGeometry composes it (4×4, millimetres)."""
    def E(x, y, z):  # EulerRotation(..., ZXY)
        return _rot("z", z) @ _rot("x", x) @ _rot("y", y)

    def inv(R):
        return _h(R.T)

    A, B = _h(np.diag([1.0, -1, -1])), _h(np.diag([-1.0, 1, -1]))
    Cl = _h(np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]))
    Cr = _h(np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]))
    S = _h(np.array([[0.0, 0, 1], [1, 0, 0], [0, 1, 0]]))
    P = _h(E(a[0], a[1], a[2]), a[3:6])
    lthigh = P @ B @ _h(t=(0, L[1], 0)) @ inv(E(*a[6:9]))
    lshin = lthigh @ _h(t=(0, 0, L[2])) @ _h(_rot("y", -a[9]))
    rthigh = P @ B @ _h(t=(0, -L[5], 0)) @ inv(E(*a[10:13]))
    rshin = rthigh @ _h(t=(0, 0, L[6])) @ _h(_rot("y", -a[13]))
    thorax = P @ A @ inv(E(0, a[26], a[27])) @ _h(t=(0, 0, -L[0]))
    lclav = thorax @ Cl @ inv(E(a[14], a[15], 0)) @ _h(t=(0, 0, -L[9]))
    luarm = lclav @ S @ inv(E(*a[16:19]))
    lfarm = luarm @ _h(t=(0, 0, -L[10])) @ _h(_rot("y", -a[19]))
    rclav = thorax @ Cr @ inv(E(a[20], a[21], 0)) @ _h(t=(0, 0, -L[13]))
    ruarm = rclav @ S @ inv(E(*a[22:25]))
    rfarm = ruarm @ _h(t=(0, 0, -L[14])) @ _h(_rot("y", -a[25]))
    head = thorax @ A @ inv(E(*a[28:31]))

    def at(M, z=0.0):
        return (M @ [0, 0, z, 1])[:3]

    return {"pelvis": at(P), "l_hip": at(lthigh), "l_knee": at(lshin), "l_ankle": at(lshin, L[3]),
            "r_hip": at(rthigh), "r_knee": at(rshin), "r_ankle": at(rshin, L[7]),
            "neck": at(thorax), "l_shoulder": at(luarm), "l_elbow": at(lfarm),
            "l_wrist": at(lfarm, -L[11]), "r_shoulder": at(ruarm), "r_elbow": at(rfarm),
            "r_wrist": at(rfarm, -L[15]), "head_top": at(head, L[17])}


def test_layout_is_31_dofs_and_round_trips_the_file_order():
    skeleton = bodytrack(LENGTHS)
    assert skeleton.layout.size == 31
    values = np.random.default_rng(0).normal(size=(4, 31))
    np.testing.assert_allclose(to_bodytrack_pose(from_bodytrack_pose(values)), values)
    with pytest.raises(InputError):
        bodytrack(LENGTHS[:17])


def test_zero_pose_by_hand():
    _, p = bodytrack(LENGTHS).forward_kinematics(np.zeros(31))
    names = bodytrack(LENGTHS).joint_names
    L = LENGTHS / 1000.0
    expected = {"l_knee": (0, L[1], -L[2]), "l_ankle": (0, L[1], -L[2] - L[3]),
                "l_shoulder": (0, L[9], L[0]), "l_elbow": (-L[10], L[9], L[0]),
                "l_wrist": (-L[10] - L[11], L[9], L[0]), "r_elbow": (-L[14], -L[13], L[0]),
                "head_top": (0, 0, L[0] + L[17])}
    for name, value in expected.items():
        np.testing.assert_allclose(p[names.index(name)], value, atol=1e-12)


def test_random_poses_match_the_reference_composition():
    skeleton = bodytrack(LENGTHS)
    rng = np.random.default_rng(1)
    values = rng.uniform(-1.5, 1.5, (10, 31))
    values[:, 3:6] = rng.uniform(-2000, 2000, (10, 3))
    _, positions = skeleton.forward_kinematics(from_bodytrack_pose(values))
    _, slow = skeleton.forward_kinematics_numpy(from_bodytrack_pose(values))
    np.testing.assert_allclose(positions, slow, atol=1e-12)
    for k in range(10):
        for name, point in reference_joints(values[k], LENGTHS).items():
            np.testing.assert_allclose(positions[k, skeleton.joint_index(name)] * 1000, point,
                                       atol=1e-9)


def _on_foreground(shared_data, skeleton, state):
    """Fraction of points along the bones that project onto each camera's FG mask."""
    cv2 = pytest.importorskip("cv2")
    folder = shared_data / "bodytrack" / "sequenceB_1"
    _, p = skeleton.forward_kinematics(state)
    j = skeleton.joint_index
    bones = [("l_hip", "l_knee"), ("l_knee", "l_ankle"), ("r_hip", "r_knee"),
             ("r_knee", "r_ankle"), ("pelvis", "neck"), ("l_shoulder", "l_elbow"),
             ("l_elbow", "l_wrist"), ("r_shoulder", "r_elbow"), ("r_elbow", "r_wrist"),
             ("head", "head_top")]
    t = np.linspace(0.0, 1.0, 20)[:, None]
    points = np.concatenate([p[j(a)] + (p[j(b)] - p[j(a)]) * t for a, b in bones]) * 1000.0
    fractions = []
    for camera in range(1, 5):
        v = np.loadtxt(folder / "CALIB" / f"Camera{camera}.cal")
        fc, cc, R, T = v[0:2], v[2:4], v[10:19].reshape(3, 3), v[19:22]
        X = points @ R.T + T  # pinhole, distortion ignored: enough to land on the mask
        u, w = np.round(X[:, :2] / X[:, 2:] * fc + cc).astype(int).T
        mask = cv2.imread(str(folder / f"FG{camera}" / "image0000.bmp"), cv2.IMREAD_GRAYSCALE)
        inside = (u >= 0) & (u < mask.shape[1]) & (w >= 0) & (w < mask.shape[0])
        hits = np.zeros(len(u), bool)
        hits[inside] = mask[w[inside], u[inside]] > 0
        fractions.append(hits.mean())
    return np.array(fractions)


def test_real_poses_land_on_the_real_silhouettes(shared_data):
    folder = shared_data / "bodytrack" / "sequenceB_1"
    skeleton = bodytrack(read_body_shape(folder / "BodyShapeParameters.txt").lengths)
    for path in (folder / "InitialPose.txt",
                 shared_data / "bodytrack" / "reference_output" / "poses_4000p_5l.txt"):
        state = from_bodytrack_pose(read_pose_values(path)[0])
        assert (_on_foreground(shared_data, skeleton, state) > 0.9).all()
    # the same root with every joint at zero does not fit the person: the check can fail
    stiff = from_bodytrack_pose(read_pose_values(folder / "InitialPose.txt")[0])
    stiff[6:] = 0.0
    assert _on_foreground(shared_data, skeleton, stiff).min() < 0.8

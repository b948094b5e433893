"""Session folders: written by hand here, and PARSEC bodytrack's real sequence folder."""

import pickle

import cv2
import numpy as np
import pytest

from pfmocap.body import load_body_model
from pfmocap.errors import InputError
from pfmocap.geometry.rigs import ring_rig
from pfmocap.io.bodytrack import read_poses
from pfmocap.io.calibration import write_calibration_toml
from pfmocap.io.session import load_session, write_session_toml


@pytest.fixture()
def session_folder(tmp_path):
    rig = ring_rig(2, size=(64, 48), focal=60)
    write_calibration_toml(rig, tmp_path / "calibration.toml")
    write_session_toml(tmp_path / "session.toml", fps=50, n_frames=3, cameras=rig.names,
                       first_frame=10, subject={"notes": "test"})
    for camera in rig.names:
        (tmp_path / "frames" / camera).mkdir(parents=True)
        (tmp_path / "masks" / camera).mkdir(parents=True)
        for number in range(10, 13):
            image = np.full((48, 64, 3), number, np.uint8)
            cv2.imwrite(str(tmp_path / "frames" / camera / f"{number:06d}.png"), image)
            if number != 11 or camera != "cam2":  # one camera lacks a mask in one frame
                mask = np.zeros((48, 64), np.uint8)
                mask[10:20, 10:30] = 255
                cv2.imwrite(str(tmp_path / "masks" / camera / f"{number:06d}.png"), mask)
    (tmp_path / "background").mkdir()
    cv2.imwrite(str(tmp_path / "background" / "cam1.png"), np.zeros((48, 64, 3), np.uint8))
    np.savez(tmp_path / "truth.npz", joint_names=np.array(["a", "b"]),
             positions=np.zeros((3, 2, 3)), states=np.zeros((3, 5)), shape=np.zeros(4),
             model=np.array("pca"))
    return tmp_path


def test_a_session_folder(session_folder):
    session = load_session(session_folder)
    assert session.cameras.names == ["cam1", "cam2"] and session.n_frames == 3
    assert session.fps == 50 and session.subject == {"notes": "test"}
    assert session.frame(2, "cam2")[0, 0, 0] == 12  # frame t is image first_frame + t
    assert session.mask(0, 0).sum() == 200 and session.mask(1, "cam2") is None
    assert session.background("cam1").shape == (48, 64, 3) and session.background(1) is None
    truth = session.truth
    assert truth["positions"].shape == (3, 2, 3) and str(truth["model"]) == "pca"
    with pytest.raises(InputError, match="frame 3 is outside"):
        session.frame(3, 0)
    with pytest.raises(InputError, match="no camera named 'cam9'"):
        session.frame(0, "cam9")


def test_frames_from_a_video(session_folder):
    folder = session_folder / "frames"
    writer = cv2.VideoWriter(str(folder / "cam1.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 50,
                             (64, 48))
    for number in range(13):
        writer.write(np.full((48, 64, 3), 10 * number, np.uint8))
    writer.release()
    for path in (folder / "cam1").iterdir():
        path.unlink()
    (folder / "cam1").rmdir()
    session = load_session(session_folder)
    assert abs(session.frame(2, "cam1").mean() - 120) <= 5  # lossy codec
    assert abs(session.frame(0, "cam1").mean() - 100) <= 5  # seeking back
    # pickled with its video open (the initialiser's worker processes get the session),
    # the copy opens its own
    again = pickle.loads(pickle.dumps(session))
    assert abs(again.frame(2, "cam1").mean() - 120) <= 5
    assert abs(session.frame(1, "cam1").mean() - 110) <= 5


def test_bad_sessions_are_named(session_folder, tmp_path_factory):
    empty = tmp_path_factory.mktemp("empty")
    with pytest.raises(InputError, match="not a session"):
        load_session(empty)
    text = (session_folder / "session.toml").read_text().replace('"cam2"', '"cam7"')
    (session_folder / "session.toml").write_text(text)
    with pytest.raises(InputError, match=r"cameras \['cam7'\] are not in calibration.toml"):
        load_session(session_folder)


def test_bodytrack_folder_opens_and_its_reference_pose_lands_on_the_masks(shared_data):
    folder = shared_data / "bodytrack" / "sequenceB_1"
    session = load_session(folder)
    assert session.cameras.names == ["CAM1", "CAM2", "CAM3", "CAM4"] and session.n_frames == 1
    assert session.frame(0, 0).shape == (480, 640)
    model = load_body_model("bodytrack", folder / "BodyShapeParameters.txt")
    state = read_poses(shared_data / "bodytrack" / "reference_output" / "poses_4000p_5l.txt")
    surface = model.vertices(model.default_shape(), state)[0]
    for index, camera in enumerate(session.cameras):
        pixels = np.round(camera.project(surface)).astype(int)
        inside = (pixels[:, 0] >= 0) & (pixels[:, 0] < 640) & (pixels[:, 1] >= 0) \
            & (pixels[:, 1] < 480)
        mask = session.mask(0, index)
        on_mask = mask[pixels[inside, 1], pixels[inside, 0]]
        assert inside.mean() > 0.99 and on_mask.mean() > 0.8, (camera.name, on_mask.mean())


@pytest.mark.parametrize("name", ["../../etc", "/tmp/elsewhere", "..", ".hidden", "a/b"])
def test_a_camera_name_cannot_lead_out_of_the_session(session_folder, name):
    """A camera named like a path (in session.toml and calibration.toml alike) is refused
    before any file is read: a session reads inside its own folder only."""
    for file in ("session.toml", "calibration.toml"):
        path = session_folder / file
        path.write_text(path.read_text().replace('"cam2"', f'"{name}"'))
    with pytest.raises(InputError, match="cannot name session files"):
        load_session(session_folder)


@pytest.mark.parametrize("line, message", [
    ("fps = nan", "fps must be a positive number"), ("fps = inf", "fps must be a positive"),
    ("fps = -5", "fps must be a positive"), ('fps = "fast"', "fps must be a positive"),
    ("n_frames = 2.5", "n_frames must be a whole number"), ("n_frames = 0", "n_frames must"),
    ("first_frame = -1", "first_frame must be a whole number"),
    ('cameras = "cam1"', "cameras must be a list"), ("cameras = [1, 2]", "cameras must be"),
    ('subject = "me"', "subject must be a table")])
def test_a_damaged_session_toml_is_refused_by_name(session_folder, line, message):
    import tomllib

    import tomli_w

    path = session_folder / "session.toml"
    document = tomllib.loads(path.read_text())
    document.update(tomllib.loads(line))
    path.write_text(tomli_w.dumps(document))
    with pytest.raises(InputError, match=message):
        load_session(session_folder)


@pytest.mark.parametrize("key, index", [("matrix", (0, 0)), ("translation", (1,)),
                                        ("rotation", (2,))])
def test_a_calibration_with_nan_is_refused(session_folder, key, index):
    import tomllib

    import tomli_w

    path = session_folder / "calibration.toml"
    document = tomllib.loads(path.read_text())
    target = document["cam_0"][key]
    for i in index[:-1]:
        target = target[i]
    target[index[-1]] = float("nan")
    path.write_text(tomli_w.dumps(document))
    with pytest.raises(InputError, match=f"{key} has values that are not finite"):
        load_session(session_folder)


def test_sixteen_bit_and_floating_point_frames_are_read_as_eight_bit(session_folder):
    """A 16-bit PNG (and a BGRA one) and a floating-point TIFF frame come back as uint8
    pictures of the same brightness, and their observation builds (Canny's edges)."""
    from pfmocap.vision.observation import observe

    frames = session_folder / "frames"
    deep = np.full((48, 64, 3), 40 * 257, np.uint16)
    deep[10:30, 20:40] = 200 * 257
    cv2.imwrite(str(frames / "cam1" / "000010.png"), deep)
    bgra = np.dstack([deep, np.full((48, 64), 65535, np.uint16)])
    cv2.imwrite(str(frames / "cam1" / "000011.png"), bgra)
    (frames / "cam2" / "000010.png").unlink()
    floating = deep[..., 0].astype(np.float32) / 65535.0
    cv2.imwrite(str(frames / "cam2" / "000010.tiff"), floating)
    session = load_session(session_folder)
    for t, camera in ((0, "cam1"), (1, "cam1"), (0, "cam2")):
        picture = session.frame(t, camera)
        assert picture.dtype == np.uint8
        assert int(picture[0, 0].min()) == 40 and int(picture[20, 30].max()) == 200
    assert observe(session, 0).n_cameras == 2


def test_pictures_of_another_size_than_the_calibrations_are_refused(session_folder):
    """Frames (or masks) at half the calibration's size: an error naming the camera and
    both sizes, not a likelihood that quietly compares the wrong pixels."""
    small = np.zeros((24, 32, 3), np.uint8)
    cv2.imwrite(str(session_folder / "frames" / "cam2" / "000010.png"), small)
    cv2.imwrite(str(session_folder / "masks" / "cam1" / "000012.png"), small[..., 0])
    session = load_session(session_folder)
    with pytest.raises(InputError, match=r"'cam2''s picture of frame 0 is 32×24, its "
                                         r"calibration's 64×48"):
        session.frame(0, "cam2")
    with pytest.raises(InputError, match=r"'cam1''s mask of frame 2 is 32×24"):
        session.mask(2, "cam1")
    assert session.frame(1, "cam2").shape == (48, 64, 3)


def test_an_unreadable_session_toml_is_named(session_folder):
    (session_folder / "session.toml").write_bytes(b"fps = \xff\xfe\n")
    with pytest.raises(InputError, match="session.toml: not valid TOML"):
        load_session(session_folder)
    (session_folder / "session.toml").unlink()
    (session_folder / "session.toml").mkdir()  # a folder where the file should be
    with pytest.raises(InputError, match="not a session"):
        load_session(session_folder)

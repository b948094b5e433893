"""The real data shipped for the tests is the developers' data, file for file."""

import filecmp

import pytest

from .conftest import DEVELOPMENT_DATA, SHIPPED_DATA


def test_the_shipped_subset_holds_what_its_readme_names():
    names = {p.relative_to(SHIPPED_DATA).as_posix() for p in SHIPPED_DATA.rglob("*")
             if p.is_file()}
    for expected in ("mocap/01_01.bvh", "mocap/131_01.bvh", "mocap/131_03.bvh",
                     "mocap/licenses/CMU_terms_excerpt.txt",
                     "bodytrack/PARSEC_LICENSE.txt", "bodytrack/bodytrack_COPYING.txt",
                     "bodytrack/sequenceB_1/CALIB/Camera4.cal",
                     "bodytrack/sequenceB_1/FG4/image0000.bmp",
                     "bodytrack/reference_output/poses_4000p_5l.txt",
                     "real/pose2sim-demo/LICENSE", "real/pose2sim-demo/videos/cam04.mp4",
                     "real/pose2sim-demo/calibration/Calib.qca.txt"):
        assert expected in names
    assert not any(name.startswith("mocap/dataset") for name in names)  # CC BY-NC: not ours
    size = sum(p.stat().st_size for p in SHIPPED_DATA.rglob("*") if p.is_file())
    assert size < 20e6


def test_every_shipped_file_equals_its_original():
    if not DEVELOPMENT_DATA.is_dir():
        pytest.skip(f"nothing to compare with: {DEVELOPMENT_DATA} is not here")
    shipped = [p for p in SHIPPED_DATA.rglob("*") if p.is_file() and p.name != "README.md"]
    assert len(shipped) > 40
    for path in shipped:
        original = DEVELOPMENT_DATA / path.relative_to(SHIPPED_DATA)
        assert filecmp.cmp(path, original, shallow=False), path

"""Where the project's real data lives, for the tests that read it."""

from pathlib import Path

import pytest

DEVELOPMENT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
SHIPPED_DATA = Path(__file__).resolve().parent / "data" / "shared"
# ../shared/data where the developers' machines have it, otherwise the subset the
# repository ships (tests/data/shared: every file the default tests read but Bandai's)
SHARED_DATA = DEVELOPMENT_DATA if DEVELOPMENT_DATA.is_dir() else SHIPPED_DATA


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The real data folder: ``../shared/data``, or the repository's shipped subset."""
    return SHARED_DATA


@pytest.fixture(scope="session")
def bandai_clip(shared_data):
    """``bandai_clip(name)`` → the path of a Bandai Namco clip; skips, saying why, on a
    clone without ``../shared/data`` (their licence, CC BY-NC, keeps them out of it)."""

    def path(name: str) -> Path:
        clip = shared_data / "mocap" / name
        if not clip.is_file():
            pytest.skip(f"{name} is Bandai Namco's (CC BY-NC 4.0), not shipped in the "
                        f"repository: it is read from {DEVELOPMENT_DATA}, absent here")
        return clip

    return path


@pytest.fixture(scope="session")
def synthetic_session(shared_data, tmp_path_factory):
    """Make (and cache for the run) small synthetic sessions: ``synthetic_session(clip,
    frames, fps, noise, seed, shape_seed, height=None, rig="humaneva4")`` → a loaded
    session."""
    from pfmocap.io.session import load_session
    from pfmocap.synth.generate import synthesise

    made = {}

    def make(clip: str = "131_01.bvh", frames: slice = slice(0, 60), fps: float = 10,
             noise: str = "realistic", seed: int = 0, shape_seed: int = 0,
             height: float | None = None, rig: str = "humaneva4"):
        key = (clip, frames.start, frames.stop, fps, noise, seed, shape_seed, height, rig)
        if key not in made:
            out = tmp_path_factory.mktemp("synthetic") / "session"
            made[key] = load_session(synthesise(shared_data / "mocap" / clip, out, rig=rig,
                                                frames=frames, fps=fps, noise=noise,
                                                seed=seed, shape_seed=shape_seed,
                                                height=height, progress=False))
        return made[key]

    return make

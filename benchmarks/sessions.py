"""The benchmarks' synthetic sessions: a clip's first seconds rendered once, kept where a
folder has them, with the 2D keypoints found in the renders where asked."""

from __future__ import annotations

from pathlib import Path

from pfmocap.io.bvh import read_bvh
from pfmocap.io.session import Session, load_session
from pfmocap.synth.generate import synthesise
from pfmocap.vision.keypoints import FILE_NAME as KEYPOINTS
from pfmocap.vision.keypoints import detect_keypoints


def clip_frames(clip: Path, seconds: float) -> slice:
    """The clip's own frames that cover its first ``seconds``."""
    return slice(0, int(round(seconds * read_bvh(clip).fps)))


def rendered_session(clip: Path, out: Path, frames: slice, *, seed: int = 0,
                     noise: str = "realistic", rig: str = "humaneva4", fps: float = 60.0,
                     keypoints: bool = False) -> Session:
    """``frames`` of ``clip`` rendered into ``out`` at ``fps`` (its shape and noise drawn
    from ``seed``, as the tracking benchmark draws its k-th clip's), or the session already
    there; with its 2D keypoints found if asked and missing."""
    if not (out / "session.toml").exists():
        synthesise(clip, out, rig=rig, frames=frames, fps=fps, noise=noise, shape_seed=seed,
                   seed=seed, progress=False)
    session = load_session(out)
    if keypoints and session.keypoints is None:
        detect_keypoints(session, progress=False).write(session.path / KEYPOINTS)
        session.forget_keypoints()
    return session

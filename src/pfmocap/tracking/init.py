"""Automatic initialisation: the subject's shape and first pose, from the session alone.

Hierarchical, as the thesis describes:

1. the root's position, by triangulating the centroids of the masks of every
   camera (the point nearest all their rays), at standing pelvis height, and the
   subject's height from the tops of the masks (the first shape component set
   to match it) — or, when every camera looks down from the ceiling, from the
   top of the masks' visual hull; once the pose is found, the height is
   corrected by the same reading of the posed model's own silhouettes;
2. the root's orientation and the torso, by annealing on the likelihood over the
   root and the spine, neck and head, the limbs held in a neutral pose (arms
   down, legs straight), from headings spread all round; silhouettes hardly
   tell front from back, so the found heading and its opposite are both carried
   through the limbs' search and the better kept;
3. the limbs down the tree — each arm, then each leg — annealed with the rest
   fixed, then everything refined together;
4. the shape (for the pca model: the first ``n_shape`` components; their
   silhouettes follow β linearly through :class:`pfmocap.body.rings.LinearRings`),
   annealed under its prior N(0, I) with the pose fixed, alternating with pose
   refinement, over the chosen frames (the pose of the later ones starts from
   the first's);
5. for the pca model (``polish`` evaluations, 0 for none), the kept subject's shape once
   more on rings linearised about it, then its shape and poses searched together on the
   whole mesh at full resolution
   (:mod:`pfmocap.tracking.polish`), where the rings' approximation no longer blurs the
   truth.

The whole search runs ``starts`` times from independent random streams (one search's
outcome depends on its stream), and the subject whose poses score best — the
likelihood over the frames plus the shape prior — is kept; only the CARRIED_STARTS
whose first poses score best go on past step 3. It writes nothing itself:
:func:`pfmocap.io.subject.write_subject` saves ``subject.json``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from pfmocap.body.skeletons import TORSO, neutral_state
from pfmocap.errors import InputError
from pfmocap.likelihood.protocol import tracking_likelihood
from pfmocap.smc.annealing import anneal
from pfmocap.tracking.centroids import triangulate_mask_centres
from pfmocap.tracking.floor import FloorContact
from pfmocap.tracking.heading import facing_alike, heading_dof, turned_round
from pfmocap.tracking.polish import polish_subject
from pfmocap.tracking.posterior import PosePosterior
from pfmocap.tracking.search import LIMB_EXPLORE, LIMBS, LocalSearch, limb_spread
from pfmocap.vision.hull import hull_top
from pfmocap.vision.observation import observe

ANKLE_HEIGHT = 0.07  # m: where a standing body's lowest joint is
HEADINGS = 12  # the grid of headings tried all round
HEADING_CANDIDATES = 3  # the best headings carried through the limbs' search
LIMB_RESTARTS = 3  # searches from the start, each limb, in the coarse search
#: the fine searches (refine_pose) anneal each limb with this share of the particles,
#: then every DOF at once by separable CMA-ES (as the tracker's refinement; its steps the
#: annealing's spreads) for an annealing's evaluations. Over bench_init's 28 sessions (7
#: clips clean and realistic, 14 wide takes), against the annealing of everything with
#: the limbs' full share: first poses 29.3 → 26.7 mm (worst 63.1 → 55.9), heights 18.1 →
#: 16.3 mm off; the full share with CMA-ES 26.3 mm and 14.4, in ~5 % more time (design notes)
FINE_LIMB_SHARE = 0.5
#: independent searches, the best-scoring kept (one search's outcome depends on its random
#: stream by up to 90 mm): over the 14 five-second benchmark sessions, one / two / four
#: starts gave first poses 39.2 / 37.2 / 31.7 mm (worst 95.6 / 95.6 / 52.8), heights
#: 20.2 / 17.9 / 15.2 mm (design notes)
STARTS = 4
START_SEED_STEP = 1000  # seeds of the starts: seed, seed + 1000, …
#: the starts carried past the first pose: those whose first poses score best (by the
#: score that picks among them). Over bench_init's 28 sessions, the start finally kept was
#: among the best two first poses in 26; the other two's refits of height and shape, a
#: third of a start's work, are saved (design notes)
CARRIED_STARTS = 2
ON_FLOOR = True  # the poses searched stand on the floor (tracking.floor)
HEIGHT_ROUNDS = 2  # corrections of the height for the posture found
#: m: the masks' tops this near the posed model's end the corrections (the pose is not
#: fitted again for less)
HEIGHT_TOLERANCE = 0.002
SHAPE_PARTICLES, SHAPE_LAYERS = 40, 6  # the annealing of the shape components, each round
SHAPE_SPREAD, SHAPE_NOISE = 0.7, 0.3  # its first cloud round the shape, and its diffusion
#: evaluations of the last polish of the kept subject, shape and pose together on the whole
#: mesh (tracking.polish; ~3 ms each), 0: none. Over the 14 five-second benchmark sessions,
#: with the tracker's refinement, 1,200 brought heights from 17 / 13 mm off to 10 / 11
#: (clean / realistic) and tracking from 20.1 / 25.5 mm to 19.0 / 24.3 (worst clip 43.5 →
#: 37.1), the initialisations taking 38–54 s (design notes)
POLISH = 1200
#: with a polish, a last round on the kept start's shape, on rings linearised about it (a
#: step of LOCAL_SHAPE_SPREAD along each component: 11 ring fits, where scoring each
#: candidate on its own exact rings took 100 and 5.6 s against 1.5; the 7 realistic
#: benchmark sessions' heights 12.1 → 10.6 mm off, first poses 27.9 → 28.0; design notes)
LOCAL_SHAPE_PARTICLES, LOCAL_SHAPE_LAYERS = 20, 5
LOCAL_SHAPE_SPREAD, LOCAL_SHAPE_NOISE = 0.3, 0.15
PLAUSIBLE_HEIGHT = (0.8, 2.5)  # m: a mask's top read outside these is not the head's
#: pyramid levels here are at the reference scale: each camera adds its own extra levels
#: (likelihood.silhouette_edge.extra_levels; 0 on the benchmark's rigs)
SEARCH_LEVEL = 3  # pyramid level of the heading and coarse limb searches
#: and of the refinements and the shape: one finer than the tracker's (over 14 synthetic
#: sessions height errors 19.3 → 16.8 mm, first poses 32.2 → 28.9 mm, 7 → 13 s; on the real
#: frame IoU 0.655 → 0.670; design notes)
REFINE_LEVEL = 1
#: the pyramid level of the score that picks among the starts: the finest, where the
#: silhouettes tell the poses apart best (one evaluation a start)
SELECT_LEVEL = 0


@dataclass
class InitialisationResult:
    """The subject: model name, shape β, measurements, the first frame's state, and the
    states found for every frame used, with how long it took."""

    model: str
    shape: np.ndarray
    measurements: dict
    initial_state: np.ndarray
    frame_states: dict = field(default_factory=dict)
    seconds: float = 0.0

    def to_json(self) -> dict:
        return {"model": self.model, "shape": self.shape.tolist(),
                "measurements": self.measurements,
                "initial_state": self.initial_state.tolist(),
                "frame_states": {str(k): v.tolist() for k, v in self.frame_states.items()},
                "seconds": round(self.seconds, 2)}


STEEP_VIEW = 0.6  # |vertical component| of a ray beyond which the mask's top is not the head


def silhouette_height(session, observation, centre: np.ndarray) -> float | None:
    """The subject's height (m) seen by the masks: in every camera that sees the subject
    from the side, the ray through the top of the mask meets the vertical line through
    ``centre`` at the top of the head (the feet stand on z = 0); the median over those
    cameras, or None when every camera looks steeply down (as from a ceiling)."""
    heights = mask_heights(session, observation, centre)
    return float(np.median(list(heights.values()))) if heights else None


def mask_heights(session, observation, centre: np.ndarray) -> dict[int, float]:
    """Per camera seeing from the side, the height of its mask's top (see
    :func:`silhouette_height`)."""
    tops = {}
    for c, mask in enumerate(observation.masks):
        if mask is None or not mask.any():
            continue
        top = np.flatnonzero(mask.any(axis=1))[0]
        tops[c] = np.array([np.flatnonzero(mask[top]).mean(), top - 0.5])
    return _heights_through(session.cameras, tops, centre)


def posed_silhouette_height(session, model, beta: np.ndarray, state: np.ndarray,
                            centre: np.ndarray, cameras: list[int]) -> dict[int, float]:
    """:func:`silhouette_height`'s construction applied to the posed model's surface, per
    camera: compared with the masks', it tells how much taller the subject is than the
    model in the pose found, whatever the posture, lean or view."""
    vertices = model.vertices(beta, state[None])[0]
    tops = {}
    for c in cameras:
        pixels = session.cameras[c].project(vertices)
        top = np.nanmin(pixels[:, 1])
        tops[c] = np.array([pixels[pixels[:, 1] < top + 1.0, 0].mean(), top])
    return _heights_through(session.cameras, tops, centre)


def posed_hull_top(session, model, beta: np.ndarray, state: np.ndarray,
                   centre: np.ndarray) -> float | None:
    """:func:`hull_top` of the posed model's own silhouettes, seen by the same cameras:
    compared with the masks', it tells how much taller the subject is than the model."""
    from pfmocap.vision.raster import rasterise

    vertices = model.vertices(beta, state[None])[0]
    masks = [rasterise(c.project(vertices), model.faces, c.size) for c in session.cameras]
    return hull_top(session.cameras, masks, centre)


def _heights_through(cameras, tops: dict[int, np.ndarray], centre: np.ndarray
                     ) -> dict[int, float]:
    """Per camera, where the ray through its top pixel meets the vertical through
    ``centre``; cameras looking steeply down are left out."""
    heights = {}
    for c, pixel in tops.items():
        origin, direction = cameras[c].ray(pixel)
        horizontal = direction[:2]
        if abs(direction[2]) > STEEP_VIEW:
            continue  # from above, the top of the mask is not the top of the head
        along = (centre[:2] - origin[:2]) @ horizontal / (horizontal @ horizontal)
        height = float(origin[2] + along * direction[2])
        if PLAUSIBLE_HEIGHT[0] <= height <= PLAUSIBLE_HEIGHT[1]:  # not a mask cut short
            heights[c] = height
    return heights


def shape_for_height(model, height: float) -> np.ndarray:
    """The mean shape with its first component set to give ``height`` (within the range the
    component reaches)."""
    from scipy.optimize import brentq

    def excess(first: float) -> float:
        beta = model.default_shape()
        beta[0] = first
        return model.measurements(beta)["height"] - height

    beta = model.default_shape()
    low, high = excess(-3.0), excess(3.0)
    if low * high > 0:
        beta[0] = -3.0 if abs(low) < abs(high) else 3.0
    else:
        beta[0] = brentq(excess, -3.0, 3.0, xtol=1e-4)
    return beta


def initialise(session, model, frames: range | list[int] | None = None, n_particles: int = 300,
               n_layers: int = 8, n_shape: int = 10, rounds: int = 2, seed: int = 0,
               progress: bool = True, search_level: int = SEARCH_LEVEL,
               refine_level: int = REFINE_LEVEL, starts: int = STARTS,
               polish: int = POLISH, keypoints: bool = True,
               workers: int | None = None) -> InitialisationResult:
    """Shape and first pose of the subject of ``session`` (see the module's docstring):
    searched ``starts`` times from independent random streams (seeds ``seed``,
    ``seed`` + START_SEED_STEP, …), keeping the subject whose poses score best (the
    likelihood at SELECT_LEVEL over ``frames``, plus the shape prior); only the
    CARRIED_STARTS whose first poses score best are carried on to the height's and the
    shape's refits. The starts run in
    ``workers`` processes at once (default: one a numba thread, at most one a start; 1:
    one after another here), each on one thread — the same subject either way. With ``polish``
    > 0 (pca model), the kept shape gets one more round on rings linearised about it
    (the starts' are linearised about the mean shape), then shape
    and poses are searched together on the whole mesh for ``polish`` evaluations
    (:mod:`pfmocap.tracking.polish`, ~3 ms each). The session's 2D keypoints, where it has
    them, enter every pose search's likelihood unless ``keypoints`` is off."""
    started = time.perf_counter()
    frames = [0] if frames is None else list(frames)
    if not frames:
        raise InputError("initialise needs at least one frame")
    if starts < 1:
        raise InputError(f"starts must be 1 or more, got {starts}")
    if polish < 0:
        raise InputError(f"polish must be 0 (none) or a number of evaluations, got {polish}")
    report = _progress(progress, started)
    estimate_shape = model.name == "pca" and n_shape > 0
    rings = None
    if estimate_shape:
        from pfmocap.body.rings import LinearRings

        rings = LinearRings(model, min(n_shape, model.n_shape))
        report("linearised the silhouettes in the first shape components")
    observations = {t: observe(session, t, keypoints=keypoints) for t in frames}
    # 1. where: the mask centroids' triangulation; how tall: the masks' tops (every start)
    first = frames[0]
    centre = triangulate_mask_centres(session, observations[first])
    height = silhouette_height(session, observations[first], centre) if estimate_shape \
        else None
    hull = None  # every camera looks down: the top of the masks' visual hull instead
    if estimate_shape and height is None:
        hull = height = hull_top(session.cameras, observations[first].masks, centre)
    beta = model.default_shape()
    if height is not None:
        beta = shape_for_height(model, height)
        report(f"measured a height of {height:.3f} m"
               + (" (the top of the masks' hull)" if hull is not None else ""))
    plan = _StartPlan(session, model, frames, keypoints, rings, centre, hull, beta, height,
                      rounds, n_particles, n_layers, search_level, refine_level)
    carried, found = _run_starts(plan, observations,
                                 [seed + START_SEED_STEP * k for k in range(starts)], report,
                                 workers)
    scores = [score for _, score in found]
    best = int(np.argmax(scores))
    if starts > 1:
        report(f"kept start {carried[best] + 1} (scores "
               f"{', '.join(f'{v:.2f}' for v in scores)})")
    result = found[best][0]
    if estimate_shape and polish > 0:  # 5. the kept subject polished
        rng = np.random.default_rng(seed + START_SEED_STEP * starts)
        result = refine_shape_locally(session, model, result, observations,
                                      rings.n_components, found[best][1], rng, n_particles,
                                      n_layers, refine_level)
        report("refined the kept shape on rings linearised about it")
        shape, states, before, after = polish_subject(
            session, model, result.shape, result.frame_states, observations,
            rings.n_components, polish, seed)
        first = next(iter(states))
        result = InitialisationResult(model.name, shape, model.measurements(shape),
                                      states[first], states)
        report(f"polished shape and pose together on the mesh ({before:.2f} → {after:.2f})")
    result.seconds = time.perf_counter() - started
    return result


@dataclass(frozen=True)
class _StartPlan:
    """What every start searches from: the session and model, the frames, whether 2D
    keypoints are used, the linearised rings, where and how tall the masks show the
    subject (``hull``: the height read from the masks' hull), the shape of that height,
    and the searches' sizes and levels."""

    session: object
    model: object
    frames: list
    keypoints: bool
    rings: object
    centre: np.ndarray
    hull: float | None
    beta: np.ndarray
    height: float | None
    rounds: int
    n_particles: int
    n_layers: int
    search_level: int
    refine_level: int

    def begin(self, observations: dict, seed: int, report) -> tuple[_Begun, float]:
        """A start's first stage from the random stream of ``seed``: its first pose, and
        the subject's score there."""
        search = self._search(observations, np.random.default_rng(seed), report)
        states = search.first_pose(self.beta)[0]
        score = subject_score(self.session, self.model, self.beta, states, observations,
                              self.rings.n_components if self.rings is not None else 0)
        return _Begun(states, search.rng), score

    def finish(self, observations: dict, begun: _Begun,
               report) -> tuple[InitialisationResult, float]:
        """The rest of a start from its first stage: the subject found, and its score."""
        search = self._search(observations, begun.rng, report)
        return search.finish(self.beta, dict(begun.states), self.height, self.rounds)

    def run(self, observations: dict, seed: int, report) -> tuple[InitialisationResult, float]:
        """One whole start from the random stream of ``seed``."""
        return self.finish(observations, self.begin(observations, seed, report)[0], report)

    def _search(self, observations: dict, rng, report) -> _StartSearch:
        return _StartSearch(self.session, self.model, self.frames, observations, self.rings,
                            self.centre, self.hull, rng, report, self.n_particles,
                            self.n_layers, self.search_level, self.refine_level)


@dataclass(frozen=True)
class _Begun:
    """A start after its first stage: the poses found (by frame) and its random stream,
    where the rest goes on (the same to the bit here or in another process)."""

    states: dict
    rng: np.random.Generator


def _run_starts(plan: _StartPlan, observations: dict, seeds: list[int], report,
                workers: int | None) -> tuple[list[int], list[tuple[InitialisationResult, float]]]:
    """The starts carried past the first pose (their indices, in ``seeds``' order; the
    CARRIED_STARTS whose first poses score best) and their (subject, score): in ``workers``
    processes of one thread where more than one (:class:`pfmocap.parallel.WorkerPool`,
    kept for both stages; each start's stream its own, so the outcome is the same as one
    after another), else here — as also where the processes fail."""
    import numba

    from pfmocap.parallel import WorkerPool

    workers = min(len(seeds), numba.get_num_threads() if workers is None else workers)
    pool = None
    if workers > 1:
        # a tiny start here first: numba's cache then holds every kernel a start runs, which
        # the workers read rather than each compiling them again (a cold start's minute)
        replace(plan, n_particles=4, n_layers=1, rounds=1).run(observations, seeds[0],
                                                              _progress(False, 0.0))
        try:
            pool = WorkerPool(workers)
            report(f"{len(seeds)} starts in {workers} processes")
        except OSError as error:
            report(f"no worker processes ({error}); the starts run one after another here")
    stage = _StartStages(plan, observations, pool, report)
    interrupted = True
    try:
        begun = stage.run(_begin_in_worker, plan.begin, [(seed,) for seed in seeds],
                          list(range(len(seeds))))
        firsts = [score for _, score in begun]
        carried = sorted(sorted(range(len(seeds)), key=lambda k: -firsts[k])[:CARRIED_STARTS])
        if len(seeds) > len(carried):
            report(f"first poses found (scores {', '.join(f'{v:.2f}' for v in firsts)}); "
                   f"starts {' and '.join(str(k + 1) for k in carried)} go on")
        found = stage.run(_finish_in_worker, plan.finish, [(begun[k][0],) for k in carried],
                          carried)
        interrupted = False
    finally:
        if stage.pool is not None:
            stage.pool.close(kill=interrupted)
    return carried, found


@dataclass
class _StartStages:
    """Runs a stage of the starts given, in the worker pool while it works, else here."""

    plan: _StartPlan
    observations: dict
    pool: object
    report: object

    def run(self, in_worker, here, jobs: list[tuple], starts: list[int]) -> list:
        """Each job's answer: ``in_worker(plan, *job)`` in the pool, or ``here(observations,
        *job, report)``; ``starts``: the jobs' start indices (for the progress)."""
        from pfmocap.parallel import WorkersFailed

        if self.pool is not None:
            try:
                return self.pool.map(in_worker, [(self.plan, *job) for job in jobs])
            except (OSError, WorkersFailed) as error:
                self.report(f"the processes failed ({str(error).splitlines()[0]}); the "
                            "starts run one after another here")
                self.pool.close()
                self.pool = None
        out = []
        for k, job in zip(starts, jobs, strict=True):
            if len(jobs) > 1:
                self.report(f"start {k + 1}")
            out.append(here(self.observations, *job, self.report))
        return out


#: a worker's observations of the frames it searched, kept for its next start
_worker_observations: dict = {}


def _observations_in_worker(plan: _StartPlan) -> dict:
    """A worker's observations of the plan's frames (made once for all its starts)."""
    key = (str(plan.session.path), tuple(plan.frames), plan.keypoints)
    if key not in _worker_observations:
        _worker_observations.clear()
        _worker_observations[key] = {t: observe(plan.session, t, keypoints=plan.keypoints)
                                     for t in plan.frames}
    return _worker_observations[key]


def _begin_in_worker(plan: _StartPlan, seed: int) -> tuple[_Begun, float]:
    return plan.begin(_observations_in_worker(plan), seed, _progress(False, 0.0))


def _finish_in_worker(plan: _StartPlan, begun: _Begun) -> tuple[InitialisationResult, float]:
    return plan.finish(_observations_in_worker(plan), begun, _progress(False, 0.0))


class _StartSearch:
    """One search of :func:`initialise`, stage by stage, from where the masks put the
    subject (``centre``), how tall they show it (``height``, None if unknown; ``hull``: the
    same, read from the masks' hull) and the shape ``beta`` of that height: the first
    pose (:meth:`first_pose`), the height against the posed model's (:meth:`fit_height`),
    the other frames' poses, the shape under its prior alternating with the poses
    (:meth:`fit_shape`), and the subject's score."""

    def __init__(self, session, model, frames: list[int], observations: dict, rings,
                 centre: np.ndarray, hull: float | None, rng, report, n_particles: int,
                 n_layers: int, search_level: int, refine_level: int) -> None:
        self.session, self.model, self.frames = session, model, frames
        self.observations, self.rings, self.centre, self.hull = observations, rings, centre, hull
        self.rng, self.report = rng, report
        self.n_particles, self.n_layers = n_particles, n_layers
        self.search_level, self.refine_level = search_level, refine_level
        self.first = frames[0]
        self._likelihoods: dict[int, object] = {}  # a level's first, the others built from it

    def finish(self, beta: np.ndarray, states: dict, height: float | None,
               rounds: int) -> tuple[InitialisationResult, float]:
        """From the first pose (``states``): the subject found, and its score."""
        likelihood = self.likelihood_for(beta, self.refine_level)  # as the first pose's
        if height is not None:
            beta, likelihood = self.fit_height(beta, states, likelihood)
        for t in self.frames[1:]:
            states[t] = self.fit_pose(likelihood, t, states[self.first])
        if self.rings is not None:
            for _ in range(rounds):
                beta = self.fit_shape(beta, states)
        total = subject_score(self.session, self.model, beta, states, self.observations,
                              self.rings.n_components if self.rings is not None else 0)
        return (InitialisationResult(self.model.name, beta, self.model.measurements(beta),
                                     states[self.first], states), total)

    def likelihood_for(self, shape: np.ndarray, level: int | None = None):
        """The likelihood of ``shape`` (its rings linearised, where they are) at ``level``
        (default: the search's): one built a level, then each shape's from it."""
        chain = self.rings.at(shape) if self.rings is not None else None
        level = self.search_level if level is None else level
        if level not in self._likelihoods:
            self._likelihoods[level] = tracking_likelihood(self.model, shape,
                                                           self.session.cameras, level,
                                                           chain=chain)
            return self._likelihoods[level]
        return self._likelihoods[level].with_shape(shape, chain)

    def fit_pose(self, likelihood, t: int, state: np.ndarray) -> np.ndarray:
        return refine_pose(likelihood, self.observations[t], state, self.rng,
                           self.n_particles, self.n_layers)

    def first_pose(self, beta: np.ndarray) -> tuple[dict, object]:
        """{first frame: the pose found there, standing where the masks put it}, and the
        likelihood at the refinement's level it was found on."""
        likelihood = self.likelihood_for(beta)
        state = standing_at(likelihood.skeleton, self.centre)
        self.report("located the subject by its masks")
        fine = self.likelihood_for(beta, self.refine_level)
        first_state, n_rivals = _first_pose(likelihood, fine, self.observations[self.first],
                                            state, self.rng, self.n_particles, self.n_layers)
        self.report(f"found the first pose ({n_rivals} facings compared)")
        return {self.first: first_state}, fine

    def fit_height(self, beta: np.ndarray, states: dict, likelihood):
        """The shape whose posed silhouettes reach as high as the masks (HEIGHT_ROUNDS
        rounds, the first pose fitted again each time; none once they are within
        HEIGHT_TOLERANCE), and the likelihood of its shape (``likelihood`` where nothing
        changed)."""
        first, observation = self.first, self.observations[self.first]
        seen = mask_heights(self.session, observation, self.centre) if self.hull is None \
            else {}
        for _ in range(HEIGHT_ROUNDS):
            compared = self._posed_excess(beta, states[first], seen)
            if compared is None or abs(compared[0]) < HEIGHT_TOLERANCE:
                break
            excess, posed_top = compared
            stature = self.model.measurements(beta)["height"]
            beta = shape_for_height(self.model, stature * (1.0 + excess / posed_top))
            likelihood = self.likelihood_for(beta, self.refine_level)
            states[first] = self.fit_pose(likelihood, first, states[first])
            self.report(f"height {self.model.measurements(beta)['height']:.3f} m for the "
                        f"posture found (the masks' tops were {1000 * excess:+.0f} mm from "
                        f"the model's)")
        return beta, likelihood

    def _posed_excess(self, beta, state, seen: dict) -> tuple[float, float] | None:
        """How much higher the masks reach than the posed model, seen alike (m), and the
        model's height so seen; None when nothing compares."""
        if self.hull is not None:
            top = posed_hull_top(self.session, self.model, beta, state, self.centre)
            return None if top is None else (self.hull - top, top)
        model_heights = posed_silhouette_height(self.session, self.model, beta, state,
                                                self.centre, list(seen))
        common = [c for c in model_heights if c in seen]
        if not common:
            return None
        return (float(np.median([seen[c] - model_heights[c] for c in common])),
                float(np.median([model_heights[c] for c in common])))

    def fit_shape(self, beta: np.ndarray, states: dict) -> np.ndarray:
        """One round: the first shape components annealed on every frame's pose under
        the shape prior, then every pose fitted again on the shape found."""
        k = self.rings.n_components
        base = beta.copy()

        def shape_score(candidates):
            out = np.empty(len(candidates))
            for i, c in enumerate(candidates):
                shape = base.copy()
                shape[:k] = c
                like = self.likelihood_for(shape, self.refine_level)
                out[i] = sum(standing_score(like, states[t][None], self.observations[t])[0]
                             for t in self.frames) - 0.5 * float(c @ c)
            return out

        start = beta[:k] + self.rng.normal(0.0, SHAPE_SPREAD, (SHAPE_PARTICLES, k))
        start[0] = beta[:k]
        found = anneal(shape_score, start, SHAPE_NOISE, SHAPE_LAYERS, 0.5, rng=self.rng,
                       variance_decay=0.6)
        beta = beta.copy()
        beta[:k] = found.best
        likelihood = self.likelihood_for(beta, self.refine_level)
        for t in self.frames:
            states[t] = self.fit_pose(likelihood, t, states[t])
        self.report("refined the shape and the poses")
        return beta


def standing_at(skeleton, centre: np.ndarray) -> np.ndarray:
    """The neutral pose standing on the floor, its pelvis above ``centre``."""
    state = neutral_state(skeleton)
    rest_joints = skeleton.joint_positions(state[None])[0]
    state[0:2] += centre[:2] - rest_joints[0, :2]
    state[2] += ANKLE_HEIGHT - rest_joints[:, 2].min()  # standing: the lowest joint ~ ankle
    return state


def _candidate_poses(likelihood, observation, state: np.ndarray, rng, n_particles: int,
                     n_layers: int) -> list[tuple[float, np.ndarray]]:
    """Candidate poses (score, state) from ``state`` standing where the subject is, the
    best first: headings all round with the torso, the best few and the best's opposite
    each carried through the limbs' search (silhouettes hardly tell front from back)."""
    skeleton = likelihood.skeleton
    heading = heading_dof(skeleton)
    search = _searcher(likelihood, observation, rng, n_particles, n_layers)
    torso = skeleton.dof_indices(TORSO)
    brief = _searcher(likelihood, observation, rng, max(n_particles // 2, 50),
                      max(n_layers - 3, 3))
    spread = _spread(torso, 0.1, 0.05, 0.2)
    spread[torso == heading] = 0.3
    scored = []
    for turn in np.linspace(-np.pi, np.pi, HEADINGS, endpoint=False):
        start = state.copy()
        start[heading] = turn
        found = brief.run(start, torso, spread)
        scored.append((float(standing_score(likelihood, found[None], observation)[0]), found))
    scored.sort(key=lambda item: -item[0])
    candidates = [found for _, found in scored[:HEADING_CANDIDATES]]
    candidates.append(turned_round(skeleton, candidates[0], heading))
    results = []
    for candidate in candidates:
        candidate = search.run(candidate, torso, _spread(torso, 0.03, 0.05, 0.1))
        candidate = _fit_limbs(search, candidate, coarse=True)
        value = float(standing_score(likelihood, candidate[None], observation)[0])
        results.append((value, candidate))
    results.sort(key=lambda item: -item[0])
    return results


def _first_pose(coarse, fine, observation, state: np.ndarray, rng, n_particles: int,
                n_layers: int) -> tuple[np.ndarray, int]:
    """A frame's pose from ``state`` (standing where the subject is): candidates searched on
    the ``coarse`` likelihood, the best and the best facing the other way refined on the
    ``fine`` one (front and back the coarse level hardly tells apart), the better kept;
    and how many facings were compared."""
    skeleton = coarse.skeleton
    found = _candidate_poses(coarse, observation, state, rng, n_particles, n_layers)
    rivals = [found[0][1]] + [s for _, s in found[1:]
                              if not facing_alike(skeleton, s, found[0][1])][:1]
    refined = [refine_pose(fine, observation, s, rng, n_particles, n_layers) for s in rivals]
    scores = standing_score(fine, np.stack(refined), observation)
    return refined[int(np.argmax(scores))], len(rivals)


def find_pose(session, model, shape: np.ndarray, frame: int, n_particles: int = 300,
              n_layers: int = 8, seed: int = 0, search_level: int = SEARCH_LEVEL,
              refine_level: int = REFINE_LEVEL, keypoints: bool = True) -> np.ndarray:
    """The subject's pose at ``frame`` for a known ``shape``: the initialiser's search of a
    first pose (where the masks put the subject, headings all round, the limbs), without
    measuring or fitting the shape. For starting a track at a frame the subject was not
    initialised on."""
    observation = observe(session, frame, keypoints=keypoints)
    if not any(mask is not None and mask.any() for mask in observation.masks):
        raise InputError(f"frame {frame} of {session.path}: every mask is empty, so there is "
                         f"no subject to find")
    rng = np.random.default_rng(seed)
    coarse = tracking_likelihood(model, shape, session.cameras, search_level)
    fine = tracking_likelihood(model, shape, session.cameras, refine_level)
    state = standing_at(coarse.skeleton, triangulate_mask_centres(session, observation))
    return _first_pose(coarse, fine, observation, state, rng, n_particles, n_layers)[0]


def _searcher(likelihood, observation, rng, n_particles: int, n_layers: int) -> LocalSearch:
    """A local search of one frame's pose on :func:`standing_score`."""
    return LocalSearch(lambda x: standing_score(likelihood, x, observation),
                       likelihood.skeleton, rng, n_particles, n_layers)


def _fit_limbs(search: LocalSearch, state: np.ndarray, coarse: bool) -> np.ndarray:
    """Each limb down the tree, arms first, then everything together: annealed in the
    coarse search; in the fine, each limb annealed with FINE_LIMB_SHARE of the particles,
    then everything by separable CMA-ES for an annealing's evaluations."""
    skeleton = search.skeleton
    limbs = search if coarse else LocalSearch(search.score, skeleton, search.rng,
                                              int(FINE_LIMB_SHARE * search.n), search.layers)
    for group in LIMBS:
        dofs = skeleton.dof_indices(group)
        state = limbs.run(state, dofs, np.full(len(dofs), limb_spread(group, coarse)),
                          restarts=LIMB_RESTARTS if coarse else 1,
                          explore=LIMB_EXPLORE if coarse else 0.0)
    everything = np.arange(skeleton.layout.size)
    spread = _spread(everything, 0.02, 0.03, 0.08)
    if coarse:
        return search.run(state, everything, spread)
    return search.refine(state, spread, search.n * search.layers)


def refine_pose(likelihood, observation, state: np.ndarray, rng, n_particles: int,
                n_layers: int) -> np.ndarray:
    """The pose refined from ``state``: the torso, each limb, then everything."""
    search = _searcher(likelihood, observation, rng, n_particles, n_layers)
    torso = likelihood.skeleton.dof_indices(TORSO)
    state = search.run(state, torso, _spread(torso, 0.03, 0.05, 0.1))
    return _fit_limbs(search, state, coarse=False)


def refine_shape_locally(session, model, subject: InitialisationResult, observations: dict,
                         n_shape: int, score: float, rng, n_particles: int, n_layers: int,
                         level: int) -> InitialisationResult:
    """One more round of the shape (its first ``n_shape`` components) round ``subject``'s,
    each candidate scored on rings linearised about ``subject``'s shape (nearer its exact
    rings than the starts' linearisation about the mean), the poses refined after; kept
    only if :func:`subject_score` on the exact rings rises above ``score``."""
    from pfmocap.body.rings import LinearRings

    states = dict(subject.frame_states)
    k = n_shape
    local = LinearRings(model, k, about=subject.shape, step=LOCAL_SHAPE_SPREAD)

    def shape_score(candidates: np.ndarray) -> np.ndarray:
        out = np.empty(len(candidates))
        for i, candidate in enumerate(candidates):
            shape = subject.shape.copy()
            shape[:k] = candidate
            out[i] = subject_score(session, model, shape, states, observations, k, level,
                                   chain=local.at(shape))
        return out

    start = subject.shape[:k] + rng.normal(0.0, LOCAL_SHAPE_SPREAD, (LOCAL_SHAPE_PARTICLES, k))
    start[0] = subject.shape[:k]
    found = anneal(shape_score, start, LOCAL_SHAPE_NOISE, LOCAL_SHAPE_LAYERS, 0.5, rng=rng,
                   variance_decay=0.6)
    beta = subject.shape.copy()
    beta[:k] = found.best
    likelihood = tracking_likelihood(model, beta, session.cameras, level)
    for t in states:
        states[t] = refine_pose(likelihood, observations[t], states[t], rng, n_particles,
                                n_layers)
    if subject_score(session, model, beta, states, observations, k) <= score:
        return subject
    first = next(iter(states))  # the first frame's, as in frames
    return InitialisationResult(model.name, beta, model.measurements(beta), states[first],
                                states, subject.seconds)


def subject_score(session, model, beta: np.ndarray, states: dict, observations: dict,
                  n_shape: int, level: int = SELECT_LEVEL, chain=None) -> float:
    """The score that picks among the starts: the log-likelihood of each frame's pose
    (``states``, by frame) with the exact rings of ``beta`` (not the linearised; or the
    ring ``chain`` given, as :func:`refine_shape_locally`'s candidates are scored) at
    ``level``, standing on the floor when ON_FLOOR, summed, plus the shape prior
    N(0, I) of its first ``n_shape`` components."""
    likelihood = tracking_likelihood(model, beta, session.cameras, level, chain=chain)
    total = sum(float(standing_score(likelihood, state[None], observations[t])[0])
                for t, state in states.items())
    return total - 0.5 * float(beta[:n_shape] @ beta[:n_shape])


def standing_score(likelihood, states: np.ndarray, observation) -> np.ndarray:
    """The log-likelihood of poses (N, D), standing on the floor when ON_FLOOR (the score
    every search of the initialiser climbs)."""
    floor = FloorContact(likelihood.chain, likelihood.skeleton) if ON_FLOOR else None
    return PosePosterior(likelihood, floor=floor).score(states, observation)


def _spread(dofs: np.ndarray, translation: float, root_rotation: float,
            angles: float) -> np.ndarray:
    out = np.full(len(dofs), angles)
    out[dofs < 3] = translation
    out[(dofs >= 3) & (dofs < 6)] = root_rotation
    return out


def _progress(enabled: bool, started: float):
    def report(message: str) -> None:
        if enabled:
            print(f"  [{time.perf_counter() - started:5.1f} s] {message}", flush=True)

    return report

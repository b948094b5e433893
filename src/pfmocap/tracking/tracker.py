"""The tracker: a particle filter over poses on a likelihood, frame by frame.

Strategies, all on :mod:`pfmocap.smc`:

* ``sir``: the thesis's Algorithm 4 — move every particle by the motion model,
  weight by the likelihood, resample when the ESS falls under half.
* ``annealed``: Deutscher & Reid — after the motion model, ``n_layers`` layers of
  annealing on the frame's likelihood (adaptive diffusion, joint limits kept).
* ``hierarchical``: annealing over subsets of the DOFs down the kinematic tree —
  root and torso (with the head) first, then the arms, then the legs — each group
  diffused alone while the others keep the values of their particles
  (partitioned sampling); ``n_layers`` layers per group; then, if asked,
  ``coupling_layers`` layers over the root, spine and hips together (``COUPLED``), with
  half the motion noise: partitioned sampling cannot shift the pelvis while bending the
  spine and hips back, which the silhouettes allow, and drifted there before the root
  followed the masks' centroid (off by default since).

Per frame it keeps the weighted-mean and the best pose, their joints, the
log-likelihood of the mean, the ESS and each joint's spread over the particles
(mm). When the best log-likelihood falls far below its running median (a lost
limb, a frame of bad masks), the frame is searched again from the last good
estimate with three times the motion noise and twice the layers; such
recoveries are counted. A slow loss — a limb left behind while the likelihood
stays fair — is fought by exploration: every frame, a share ``explore`` of the
particles has one limb (shoulder and elbow, or hip and knee, within the group
being searched) drawn afresh inside the visual hull of the masks
(:mod:`pfmocap.tracking.exploration`), so that a limb the silhouettes show
elsewhere can be found again; with ``recover_arms`` (the hierarchical strategy's
default) one arm a frame is also searched among hull-consistent arms sticking out of
the body and moved, in every particle, where that beats the current arm (counted as
a recovery); with ``recover_feet``, a foot whose heel and toe tip three cameras' 2D
keypoints put elsewhere gets the ankle angles that reach them where they score better
(:meth:`pfmocap.tracking.exploration.LimbExploration.keypoint_foot`). With
``self_intersection``, poses that put a limb through the torso or one leg through the
other are penalised (:mod:`pfmocap.tracking.collisions`).
A wrong heading is revisited: every ``heading_check`` frames the best pose turned front to
back, limbs where the other side's were (:func:`pfmocap.tracking.heading.front_to_back`,
the pose silhouettes confuse with it), is refined and scored, and the whole cloud moves
to it where it scores better by ``HEADING_MARGIN`` (2D keypoints tell the two apart;
counted as a recovery).
Each frame's search ends with a local refinement of the weighted mean on the
likelihood at the finer ``refine_level`` (:mod:`pfmocap.tracking.refine`), and the
whole cloud moves with it.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from pfmocap.body.skeletons import LEFT_ARM, LEFT_LEG, RIGHT_ARM, RIGHT_LEG, TORSO
from pfmocap.errors import InputError
from pfmocap.files import read_npz, write_npz
from pfmocap.likelihood.protocol import PoseLikelihood, varying
from pfmocap.smc.annealing import anneal
from pfmocap.smc.resampling import resample
from pfmocap.smc.weights import Weights
from pfmocap.tracking.centroids import triangulate_mask_centres
from pfmocap.tracking.collectors import Collector, TrackedFrame, default_collectors
from pfmocap.tracking.collisions import SelfIntersection
from pfmocap.tracking.exploration import FOOT_MARGIN, LimbExploration
from pfmocap.tracking.floor import FloorContact
from pfmocap.tracking.heading import front_to_back, heading_dof
from pfmocap.tracking.motion import ConstantVelocity, RandomWalk
from pfmocap.tracking.posterior import PoseModel, PosePosterior
from pfmocap.tracking.refine import POPULATION as REFINE_POPULATION
from pfmocap.tracking.refine import refine_pose
from pfmocap.vision.observation import observe

STRATEGIES = ("sir", "annealed", "hierarchical")
GROUPS = (TORSO, LEFT_ARM + RIGHT_ARM, LEFT_LEG + RIGHT_LEG)
#: the joints whose DOFs partitioned sampling splits between its groups although the
#: silhouettes tie them (the pelvis shifted and the spine and hips bent back), annealed
#: together at the end of each frame (design notes)
COUPLED = (*TORSO[:3], LEFT_LEG[0], RIGHT_LEG[0])  # pelvis, spine, thorax and the hips
COUPLING_SCALE = 0.5  # × the motion model's σ, for that last annealing
RECOVERY_DROP = 10.0  # a best log-likelihood this far under the running median is a loss
#: the front-to-back check: the reflected pose's refinement (evaluations, in steps of this
#: many × the motion model's σ), and how much better it must score to be taken
HEADING_EVALUATIONS, HEADING_STEP, HEADING_MARGIN = 400, 2.0, 2.0
#: a frame's steps, as :attr:`TrackResult.seconds` times them
STEPS = ("observation", "centroid", "annealing", "refinement", "search again", "arm recovery",
         "foot recovery", "heading check", "summary")


class StepClock:
    """Seconds spent in each named step (:data:`STEPS`), summed: ``with clock("annealing"):
    …``; a step timed inside another counts for itself alone."""

    def __init__(self) -> None:
        self.seconds = dict.fromkeys(STEPS, 0.0)
        self._open: list[list] = []  # [step, start, seconds of the steps inside]

    @contextmanager
    def __call__(self, step: str):
        self._open.append([step, time.perf_counter(), 0.0])
        try:
            yield
        finally:
            _, started, inner = self._open.pop()
            spent = time.perf_counter() - started
            self.seconds[step] += spent - inner
            if self._open:
                self._open[-1][2] += spent


@dataclass(frozen=True)
class TrackerSettings:
    """How the tracker searches each frame (the module's docstring has the method; the
    design notes what each default measured)."""

    strategy: str = "hierarchical"  # one of STRATEGIES
    #: particles of the cloud: 400 without coupling layers tracked the 14 wide takes as 800
    #: with 3 did (21.7 against 21.5 mm, longest loss 9 frames against 8) in 0.4–0.6× the
    #: time a frame (design notes)
    n_particles: int = 400
    n_layers: int = 5  # annealing layers a group of DOFs (the annealed strategy: in all)
    motion: str = "random_walk"  # or "constant_velocity"
    motion_scale: float = 0.5  # × the RATES of tracking.motion
    limits: str = "reflect"  # how the motion model keeps joint limits: tracking.motion
    survival_rate: float = 0.5  # the annealing's target share of surviving particles
    self_intersection: bool = False  # penalise limbs through the body (tracking.collisions)
    floor: bool = False  # penalise body points below the floor, z = 0 (tracking.floor)
    explore: float = 0.1  # share of particles with one limb redrawn inside the masks' hull
    #: search one arm a frame among poses sticking out of the body; None: for the
    #: hierarchical strategy only (with sir and annealed it took wrong arms: design notes)
    recover_arms: bool | None = None
    #: where three cameras' keypoints agree on a foot's heel and toe tip, far from the
    #: foot's, try the ankle angles that reach them (tracking.exploration.keypoint_foot)
    recover_feet: bool = True
    #: layers of a last annealing, hierarchical only, over COUPLED together (0: none; since
    #: the root follows the masks' centroid, 3 bought 0.1 mm at 800 particles: design notes)
    coupling_layers: int = 0
    #: move every particle's root by how far the masks' centroid moved since the last
    #: frame, before the motion model (tracking.centroids)
    follow_centroid: bool = True
    #: likelihood evaluations of each frame's last refinement (0: none), at pyramid level
    #: ``refine_level`` where the likelihood has levels (or the search's own, if finer),
    #: in steps of ``refine_step`` × the motion model's σ, ``refine_population`` candidates
    #: a generation
    refine_evaluations: int = 3000
    refine_level: int = 1
    refine_step: float = 1.0
    refine_population: int = REFINE_POPULATION
    #: the session's 2D keypoints in the likelihood, where it has them (likelihood.keypoints)
    keypoints: bool = True
    #: every this many frames (from the first; 0: never), the best pose turned front to
    #: back (tracking.heading) is refined and scored, and taken where it is better
    heading_check: int = 10
    seed: int = 0


@dataclass
class TrackResult:
    """Per frame (T): ``states`` (weighted means), ``best`` states, ``joints`` (T, J, 3) of
    the means, ``log_likelihood`` of the means, ``ess``, ``spread_mm`` (T, J), the session
    frame numbers ``frames``, the frames that needed a recovery, and the settings;
    smoothed offline, ``states`` and ``joints`` are the smoothed ones."""

    frames: np.ndarray
    states: np.ndarray
    best: np.ndarray
    joints: np.ndarray
    log_likelihood: np.ndarray
    ess: np.ndarray
    spread_mm: np.ndarray
    recoveries: list[int] = field(default_factory=list)
    settings: dict = field(default_factory=dict)
    #: per frame, what the tracker's other collectors kept (tracking.collectors), by name
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    #: after :func:`pfmocap.tracking.smoothing.smooth_result`: the means before smoothing
    filtered_states: np.ndarray | None = None
    filtered_joints: np.ndarray | None = None
    #: seconds spent in each step of the frames tracked by this run (:data:`STEPS`)
    seconds: dict[str, float] = field(default_factory=dict)


@dataclass
class TrackState:
    """Where a run of the tracker is: frames done, the particles, the last best and mean
    poses, the best log-likelihoods so far, the per-frame outputs (each collector's, by
    name), the recoveries, and the random generator — everything to carry on after an
    interruption."""

    done: int
    particles: np.ndarray
    previous_best: np.ndarray
    last_good: np.ndarray
    rng: np.random.Generator
    history: list = field(default_factory=list)
    outputs: dict = field(default_factory=dict)
    recoveries: list = field(default_factory=list)
    #: the masks' centroid at the last frame (tracking.centroids), if known
    centre: np.ndarray | None = None

    def count_recovery(self, t: int) -> None:
        """Frame ``t`` needed a recovery (counted once however many it needed)."""
        if not self.recoveries or self.recoveries[-1] != t:
            self.recoveries.append(int(t))

    def save(self, path: str | os.PathLike) -> Path:
        """Write the state atomically (an .npz; the generator's state as JSON)."""
        arrays = {f"output_{k}": np.array(v) for k, v in self.outputs.items()}
        return write_npz(path, done=np.array(self.done), particles=self.particles,
                         previous_best=self.previous_best, last_good=self.last_good,
                         history=np.array(self.history, dtype=float),
                         recoveries=np.array(self.recoveries, dtype=np.int64),
                         centre=np.full(3, np.nan) if self.centre is None else self.centre,
                         rng=np.array(json.dumps(self.rng.bit_generator.state)), **arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> TrackState:
        """A saved state; a damaged or incomplete checkpoint is an InputError naming it."""
        data = read_npz(path, "tracking checkpoint")
        try:
            rng = np.random.default_rng()
            rng.bit_generator.state = json.loads(str(data["rng"]))
            outputs = {k.removeprefix("output_"): list(v) for k, v in data.items()
                       if k.startswith("output_")}
            centre = data.get("centre")
            state = cls(int(data["done"]), data["particles"], data["previous_best"],
                        data["last_good"], rng, list(data["history"]), outputs,
                        [int(v) for v in data["recoveries"]],
                        None if centre is None or np.isnan(centre).any() else centre)
        except (KeyError, ValueError, TypeError, OverflowError) as error:
            raise InputError(f"{path}: not a complete tracking checkpoint ({error!r})") from None
        state._check(path)
        return state

    def _check(self, path) -> None:
        """A loaded state's arrays of their shapes, finite where they are poses."""
        particles = self.particles
        if particles.ndim != 2 or not np.issubdtype(particles.dtype, np.floating) \
                or len(particles) == 0:
            raise InputError(f"{path}: the particles must be (N, D) numbers, got "
                             f"{particles.dtype} {particles.shape}")
        poses = (particles, self.previous_best, self.last_good)
        if self.previous_best.shape != particles.shape[1:] or self.last_good.shape != \
                particles.shape[1:] or not all(np.issubdtype(a.dtype, np.number)
                                               and np.isfinite(a).all() for a in poses):
            raise InputError(f"{path}: the particles and the last poses must be finite "
                             f"numbers of {particles.shape[1]} values")
        if self.done < 0 or any(len(v) != self.done for v in self.outputs.values()) or \
                len(self.history) != self.done:
            raise InputError(f"{path}: {self.done} frames done, but the outputs or the "
                             "history hold another number")


class Tracker:
    """Track a body of shape ``beta`` through a session with ``likelihood``; each frame
    kept by :func:`pfmocap.tracking.collectors.default_collectors` and ``collectors``."""

    def __init__(self, model, beta: np.ndarray, likelihood: PoseLikelihood,
                 settings: TrackerSettings = TrackerSettings(),
                 collectors: Sequence[Collector] = ()) -> None:
        if settings.strategy not in STRATEGIES:
            raise InputError(f"strategy must be one of {', '.join(STRATEGIES)}, got "
                             f"{settings.strategy!r}")
        if settings.n_particles < 2 or settings.n_layers < 1:
            raise InputError("the tracker needs at least 2 particles and 1 layer")
        if settings.coupling_layers < 0:
            raise InputError(f"coupling_layers must be 0 or more, got {settings.coupling_layers}")
        if settings.heading_check < 0:
            raise InputError(f"heading_check is a number of frames, 0 for never, got "
                             f"{settings.heading_check}")
        if settings.refine_evaluations < 0 or settings.refine_step <= 0:
            raise InputError(f"refine_evaluations must be 0 or more and refine_step positive, "
                             f"got {settings.refine_evaluations} and {settings.refine_step}")
        if settings.refine_population < 4:
            raise InputError(f"refine_population must be 4 or more, got "
                             f"{settings.refine_population}")
        self.model, self.beta, self.likelihood = model, model.check_shape(beta), likelihood
        self.settings = settings
        self.skeleton = model.skeleton_for(self.beta)
        self.groups = [self.skeleton.dof_indices(group) for group in GROUPS
                       if any(name in self.skeleton.joint_names for name in group)]
        self.coupled = self.skeleton.dof_indices(
            tuple(name for name in COUPLED if name in self.skeleton.joint_names))
        self.collisions = SelfIntersection(self.skeleton) if settings.self_intersection \
            else None
        self.floor = FloorContact(model.ring_chain(self.beta), self.skeleton, standing=False) \
            if settings.floor else None
        self.posterior = PosePosterior(likelihood, self.collisions, self.floor)
        if not 0.0 <= settings.explore < 1.0:
            raise InputError(f"explore is a share of the particles in [0, 1), got "
                             f"{settings.explore}")
        self.exploration = LimbExploration(self.skeleton)
        self.collectors = default_collectors(self.skeleton, likelihood) + list(collectors)
        names = [c.name for c in self.collectors]
        if len(set(names)) != len(names):
            raise InputError(f"two collectors of the same name among {names}")
        self._cameras = likelihood.cameras  # for the masks' visual hull
        #: the refinement's likelihood: this one at refine_level where it has levels (never
        #: coarser than the search's)
        self.fine_likelihood = likelihood.at_level(min(settings.refine_level, likelihood.level))
        free = [block for joint, block in zip(self.skeleton.joints, self.skeleton.layout.slices,
                                              strict=True) if joint.kind == "free"]
        self._translation = slice(free[0].start, free[0].start + 3) if free else None
        self._heading = heading_dof(self.skeleton) if free else None
        self.clock = StepClock()  # each track's steps timed afresh

    def _centre(self, session, observation) -> np.ndarray | None:
        """The masks' centroid this frame (None if not followed or not found)."""
        if not self.settings.follow_centroid or self._translation is None \
                or observation.masks is None:
            return None
        try:
            return triangulate_mask_centres(session, observation)
        except InputError:  # masks in fewer than two cameras: the motion model alone
            return None

    def _score(self, poses: np.ndarray, observation, likelihood=None) -> np.ndarray:
        return self.posterior.score(poses, observation, likelihood)

    def _recover_arm(self, particles, best, best_ll, motion, observation, rng, state):
        """:meth:`LimbExploration.recover_arm` on this frame's arm (left and right by
        turns); an arm found moves in every particle (:meth:`_move_limb`)."""
        pose = motion.pose(best[None])[0]
        found = self.exploration.recover_arm(
            pose, state.done % 2, lambda x: self._score(x, observation), rng, self._cameras,
            observation.masks, keypoints=observation.keypoints)
        if found is None:
            return particles, best, best_ll
        return self._move_limb(found[0], pose, particles, best, motion, observation, rng,
                               state)

    def _recover_foot(self, side, particles, best, best_ll, motion, observation, rng, state):
        """:meth:`LimbExploration.keypoint_foot` of the ``side`` foot, taken where it
        scores FOOT_MARGIN above the current foot (:meth:`_move_limb`)."""
        pose = motion.pose(best[None])[0]
        candidate = self.exploration.keypoint_foot(pose, side, self._cameras,
                                                   observation.keypoints)
        if candidate is None:
            return particles, best, best_ll
        current, found = self._score(np.stack([pose, candidate]), observation)
        if found <= current + FOOT_MARGIN:
            return particles, best, best_ll
        return self._move_limb(candidate, pose, particles, best, motion, observation, rng,
                               state)

    def _move_limb(self, new_pose, pose, particles, best, motion, observation, rng, state):
        """The DOFs where ``new_pose`` differs from ``pose`` set in every particle (with the
        motion model's noise, velocities zeroed) and in the best; a recovery.
        (particles, best, best log-likelihood)."""
        d = self.skeleton.layout.size
        changed = np.flatnonzero(new_pose != pose)
        particles, best = particles.copy(), best.copy()
        layout = self.skeleton.layout
        jitter = rng.normal(0.0, 1.0, (len(particles), len(changed))) * motion.sigma[changed]
        particles[:, changed] = np.clip(new_pose[changed] + jitter, layout.lower[changed],
                                        layout.upper[changed])
        best[changed] = new_pose[changed]
        if motion.state_size > d:  # constant velocity: the found arm starts still
            particles[:, changed + d] = 0.0
            best[changed + d] = 0.0
        state.count_recovery(observation.t)
        best_ll = float(self.likelihood.log_likelihood(new_pose[None], observation)[0])
        return particles, best, best_ll

    def _check_heading(self, particles, best, motion, observation, rng, state):
        """The best pose turned front to back, refined; where it scores better by
        HEADING_MARGIN, the cloud starts afresh round it (velocities zeroed) and the frame
        counts as a recovery. (particles, best)."""
        layout, d = self.skeleton.layout, self.skeleton.layout.size
        pose = motion.pose(best[None])[0]
        current = float(self._score(pose[None], observation)[0])
        turned, _, turned_score = refine_pose(
            lambda x: self._score(x, observation), front_to_back(self.skeleton, pose,
                                                                  self._heading),
            HEADING_STEP * motion.sigma[:d], layout.lower, layout.upper, HEADING_EVALUATIONS,
            seed=int(rng.integers(1, 2 ** 31)))
        if turned_score <= current + HEADING_MARGIN:
            return particles, best
        particles = motion.start(turned, len(particles), rng, spread=0.5)
        particles[0] = motion.start(turned, 1, rng, spread=0.0)[0]
        state.count_recovery(observation.t)
        return particles, particles[0].copy()

    def state_space_model(self, fps: float, first_pose: np.ndarray) -> PoseModel:
        """The tracker's motion model at ``fps`` and its posterior as an
        :class:`pfmocap.smc.StateSpaceModel` (particles round ``first_pose``), which every
        frame's moves and scores go through."""
        kinds = {"random_walk": RandomWalk, "constant_velocity": ConstantVelocity}
        if self.settings.motion not in kinds:
            raise InputError(f"motion must be one of {', '.join(kinds)}, got "
                             f"{self.settings.motion!r}")
        motion = kinds[self.settings.motion](self.skeleton, fps, self.settings.motion_scale,
                                             self.settings.limits)
        return PoseModel(motion, self.posterior, first_pose, spread=0.5)

    def _search(self, particles, model: PoseModel, observation, rng, noise_scale: float = 1.0,
                layer_scale: int = 1, move=None, steps=("annealing", "refinement")
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Weighted particles after this frame's search: (particles, weights, best).
        ``move``, for the hierarchical strategy, applies the motion model group by group;
        ``steps``: the clock's names of the search and of its refinement."""
        s = self.settings
        d = self.skeleton.layout.size
        motion = model.motion

        def log_likelihood(x):
            return model.log_likelihood(observation.t, x, observation)

        if s.strategy == "sir":
            ll = log_likelihood(particles)
            weights = Weights.from_log(ll - ll.max(), where=f" at frame {observation.t}").W
            with self.clock(steps[1]):
                return self._refine(particles, weights, particles[int(np.argmax(ll))],
                                    motion, observation, rng)
        bounds = model.bounds()
        sigma = np.zeros(motion.state_size)
        groups = [np.arange(d)] if s.strategy == "annealed" else self.groups
        # (DOFs, layers, scale of σ, moved and explored first?) for each annealing
        stages = [(group, s.n_layers, 1.0, True) for group in groups]
        if s.strategy == "hierarchical" and s.coupling_layers > 0 and self.coupled.size:
            stages.append((self.coupled, s.coupling_layers, COUPLING_SCALE, False))
        best, best_ll, weights = particles[0], -np.inf, None
        for k, (group, layers, scale, partition) in enumerate(stages):
            if k > 0:
                particles = particles[resample(weights, "systematic", rng)]
            if partition:
                if move is not None:  # partitioned sampling: this group moves now, alone
                    moved = move(particles)
                    columns = group if motion.state_size == d \
                        else np.concatenate([group, group + d])
                    particles = particles.copy()
                    particles[:, columns] = moved[:, columns]
                particles = self.exploration.draw(particles, group,
                                                  int(s.explore * len(particles)), rng,
                                                  self._cameras, observation.masks)
            sigma[:] = 0.0
            sigma[group] = noise_scale * scale * motion.sigma[group]
            with varying(self.likelihood, group):  # the rest of each body drawn once
                result = anneal(log_likelihood, particles, sigma, layers * layer_scale,
                                s.survival_rate, bounds=bounds, rng=rng)
            particles, weights = result.particles, result.weights
            if result.best_log_likelihood > best_ll:
                best, best_ll = result.best, result.best_log_likelihood
        with self.clock(steps[1]):
            return self._refine(particles, weights, best, motion, observation, rng)

    def _refine(self, particles, weights, best, motion, observation, rng):
        """The weighted mean refined on the finer likelihood; every particle moved by as
        much, and the refined pose the best (its velocities, if any, the best's)."""
        s = self.settings
        if s.refine_evaluations == 0:
            return particles, weights, best
        layout = self.skeleton.layout
        d = layout.size
        mean = weights @ particles[:, :d]
        refined, _, _ = refine_pose(
            lambda x: self._score(x, observation, self.fine_likelihood), mean,
            s.refine_step * motion.sigma, layout.lower, layout.upper, s.refine_evaluations,
            seed=int(rng.integers(1, 2 ** 31)), population=s.refine_population)
        particles = particles.copy()
        particles[:, :d] = np.clip(particles[:, :d] + (refined - mean), layout.lower,
                                   layout.upper)
        best = best.copy()
        best[:d] = refined
        return particles, weights, best

    def start(self, initial_state: np.ndarray, fps: float) -> TrackState:
        """The tracker's state before the first frame: particles round ``initial_state``."""
        initial_state = np.asarray(initial_state, dtype=float)
        if initial_state.shape != (self.skeleton.layout.size,):
            raise InputError(f"the initial state must have {self.skeleton.layout.size} values, "
                             f"got shape {initial_state.shape}")
        rng = np.random.default_rng(self.settings.seed)
        model = self.state_space_model(fps, initial_state)
        particles = model.initial(rng, self.settings.n_particles)
        particles[0] = model.motion.start(initial_state, 1, rng, spread=0.0)[0]
        return TrackState(done=0, particles=particles, previous_best=particles[0].copy(),
                          last_good=initial_state.copy(), rng=rng)

    def _track_frame(self, session, t: int, model: PoseModel, state: TrackState,
                     rng) -> None:
        """One frame, in named steps: predict, search, recover (a lost frame, an arm, a
        foot, the heading), summarise."""
        clock = self.clock
        with clock("observation"):
            observation = observe(session, t, keypoints=self.settings.keypoints)
        with clock("centroid"):
            mask_centre = self._centre(session, observation)
        shift = None if mask_centre is None or state.centre is None \
            else mask_centre - state.centre
        motion = model.motion
        with clock("annealing"):
            moved, move = self._predict(state, model, shift, rng)
            particles, weights, best = self._search(moved, model, observation, rng, move=move)
            best_ll = float(self.likelihood.log_likelihood(motion.pose(best[None]),
                                                           observation)[0])
        if self._frame_lost(state, best_ll):
            with clock("search again"):
                particles, weights, best, best_ll = self._search_again(
                    moved, model, observation, shift, rng, state)
        particles, weights, best, best_ll = self._recover(particles, weights, best, best_ll,
                                                          motion, observation, rng, state)
        with clock("summary"):
            self._summarise(state, particles, weights, best, best_ll, motion, observation,
                            mask_centre, rng)

    def _predict(self, state: TrackState, model: PoseModel, shift, rng):
        """The particles moved by the motion model — for the hierarchical strategy, a
        ``move`` applied group by group in the search instead — the last best kept as a
        candidate, and all shifted where the masks say the body went. (particles, move)."""
        particles, move = state.particles, None
        if state.done == 0:
            return particles, move
        t = state.done
        if self.settings.strategy == "hierarchical":
            def move(x):
                return model.transition(rng, t, x)
        else:
            particles = model.transition(rng, t, particles)
        particles[0] = state.previous_best
        if shift is not None:
            particles = particles.copy()
            particles[:, self._translation] += shift
        return particles, move

    def _frame_lost(self, state: TrackState, best_ll: float) -> bool:
        """Whether the best log-likelihood fell RECOVERY_DROP below its running median."""
        history = state.history
        return len(history) >= 5 and best_ll < np.median(history[-20:]) - RECOVERY_DROP

    def _search_again(self, moved, model: PoseModel, observation, shift, rng,
                      state: TrackState):
        """The frame searched again from the last good estimate (moved by ``shift``) with
        three times the motion noise and twice the layers; a recovery.
        (particles, weights, best, best log-likelihood)."""
        last_good = state.last_good.copy()
        if shift is not None:
            last_good[self._translation] += shift
        motion = model.motion
        start = motion.start(last_good, self.settings.n_particles, rng, spread=3.0)
        if motion.state_size > len(last_good):  # keep the velocities
            start[:, len(last_good):] = moved[:, len(last_good):]
        particles, weights, best = self._search(start, model, observation, rng,
                                                noise_scale=3.0, layer_scale=2,
                                                steps=("search again", "search again"))
        best_ll = float(self.likelihood.log_likelihood(motion.pose(best[None]),
                                                       observation)[0])
        state.recoveries.append(int(observation.t))
        return particles, weights, best, best_ll

    def _recover(self, particles, weights, best, best_ll, motion, observation, rng,
                 state: TrackState):
        """An arm searched afresh (the hierarchical strategy's default), and every
        ``heading_check`` frames the heading revisited. (particles, weights, best, best
        log-likelihood)."""
        s = self.settings
        recover = s.recover_arms if s.recover_arms is not None else s.strategy == "hierarchical"
        if recover:
            with self.clock("arm recovery"):
                particles, best, best_ll = self._recover_arm(particles, best, best_ll, motion,
                                                             observation, rng, state)
        if s.recover_feet and observation.keypoints is not None:
            with self.clock("foot recovery"):
                for side in ("l", "r"):
                    particles, best, best_ll = self._recover_foot(
                        side, particles, best, best_ll, motion, observation, rng, state)
        if s.heading_check and self._heading is not None \
                and state.done % s.heading_check == 0:
            with self.clock("heading check"):
                particles, turned = self._check_heading(particles, best, motion, observation,
                                                        rng, state)
            if turned is not best:
                best = turned
                weights = np.full(len(particles), 1.0 / len(particles))
                best_ll = float(self.likelihood.log_likelihood(motion.pose(best[None]),
                                                               observation)[0])
        return particles, weights, best, best_ll

    def _summarise(self, state: TrackState, particles, weights, best, best_ll: float, motion,
                   observation, mask_centre, rng) -> None:
        """The frame's outputs (every collector's value of the weighted sample), and the
        state carried to the next frame, resampled."""
        state.history.append(best_ll)
        frame = TrackedFrame(int(observation.t), motion.pose(particles), weights,
                             motion.pose(best[None])[0], observation)
        for collector in self.collectors:
            state.outputs.setdefault(collector.name, []).append(collector.collect(frame))
        state.last_good, state.previous_best, state.centre = frame.mean, best, mask_centre
        state.particles = particles[resample(weights, "systematic", rng)]
        state.done += 1

    def track(self, session, initial_state: np.ndarray | None = None,
              frames: range | None = None, progress: bool = True,
              resume: TrackState | None = None,
              on_frame: Callable[[TrackState], None] | None = None) -> TrackResult:
        """Track ``frames`` of ``session`` (all by default) from ``initial_state``, the pose
        of the first of them — or carry on from ``resume`` (a saved :class:`TrackState`).
        ``on_frame(state)`` runs after every frame (to save checkpoints, say)."""
        s = self.settings
        frames = range(session.n_frames) if frames is None else frames
        if len(frames) == 0:
            raise InputError("no frame to track")
        if resume is None:
            if initial_state is None:
                raise InputError("the tracker needs an initial state or a state to resume")
            resume = self.start(initial_state, session.fps)
        state, rng = resume, resume.rng
        model = self.state_space_model(session.fps, state.last_good if initial_state is None
                                       else initial_state)
        if state.done > len(frames):
            raise InputError(f"the saved state has {state.done} frames, more than the "
                             f"{len(frames)} asked for")
        iterator = frames[state.done:]
        if progress:
            from tqdm import tqdm

            iterator = tqdm(iterator, desc=f"tracking ({s.strategy})", unit="frame",
                            initial=state.done, total=len(frames))
        self.clock = StepClock()
        for t in iterator:
            self._track_frame(session, int(t), model, state, rng)
            if on_frame is not None:
                on_frame(state)
        out = {name: np.array(values) for name, values in state.outputs.items()}
        states = out.pop("states")
        return TrackResult(frames=np.array(list(frames)), states=states, best=out.pop("best"),
                           joints=self.skeleton.joint_positions(states),
                           log_likelihood=out.pop("log_likelihood"), ess=out.pop("ess"),
                           spread_mm=out.pop("spread"), recoveries=list(state.recoveries),
                           settings=self._settings(), extra=out,
                           seconds=dict(self.clock.seconds))

    def _settings(self) -> dict:
        """The tracker's settings, with its likelihood's (level, extra levels, weights) where
        it has them."""
        image = getattr(self.likelihood, "settings", None)
        return asdict(self.settings) if image is None else {**asdict(self.settings),
                                                             "likelihood": asdict(image)}

"""Build pfmocap's data-driven body model (``src/pfmocap/body/data/pca_body.npz``) from anny.

Offline only: needs torch and the ``anny`` package (``pip install torch==2.13.0``
first, then ``pip install anny==0.6.2``); ``import pfmocap`` never needs them.

1. Sample a population of adult phenotypes (seeded) and take each body's rest
   mesh, turned from anny's A-pose into pfmocap's T-pose with anny's own
   skinning (upper arms then forearms turned to horizontal), soles on z = 0.
2. Principal components of the vertex positions; keep the fewest that
   reproduce held-out bodies within ``--max-error-mm`` at every vertex.
   Coefficients β are in population standard deviations (β = 0: the mean
   adult, prior N(0, I)).
3. The standard skeleton's joints, taken from anny's bone heads, regressed on
   the same coefficients (exact when the joints are linear in them).
4. Skin weights folded from anny's 104 bones onto the 21 standard joints (twist,
   finger, toe, eye and jaw bones into their mapped ancestors), up to 6 per vertex,
   with each blended joint's own rest point of the vertex.
5. A tracking proxy: the mean mesh decimated to about 3000 triangles on a subset of
   its vertices (needs ``pip install fast-simplification``).

    ANNY_CACHE_DIR=/tmp/anny WARP_CACHE_PATH=/tmp/warp python tools/build_body_model.py
    ... python tools/build_body_model.py --fixture tests/body/fixtures/anny_bodies.npz
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parents[1] / "src" / "pfmocap" / "body" / "data" / "pca_body.npz"

#: anny bone whose head is each standard joint (names of pfmocap.body.skeletons.standard()).
JOINT_BONES = {
    "pelvis": "root", "spine": "spine03", "thorax": "spine01", "neck": "neck01", "head": "head",
    **{f"{s}_{ours}": f"{theirs}.{side}" for s, side in (("l", "L"), ("r", "R"))
       for ours, theirs in (("clavicle", "clavicle"), ("shoulder", "upperarm01"),
                            ("elbow", "lowerarm01"), ("wrist", "wrist"), ("hip", "upperleg01"),
                            ("knee", "lowerleg01"), ("ankle", "foot"), ("toe", "toe3-1"))},
}
STANDARD_JOINTS = ("pelvis", "spine", "thorax", "neck", "head", "l_clavicle", "l_shoulder",
                   "l_elbow", "l_wrist", "r_clavicle", "r_shoulder", "r_elbow", "r_wrist",
                   "l_hip", "l_knee", "l_ankle", "l_toe", "r_hip", "r_knee", "r_ankle", "r_toe")


def _align(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking direction a to direction b."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(a @ b)
    if s < 1e-12:
        return np.eye(3)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]]) / s
    angle = np.arctan2(s, c)
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def sample_phenotypes(rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    """Adults: age 0.67–1 (≈16 to 90 years), height 0.2–0.6, the rest uniform on [0, 1]."""
    return {"gender": rng.uniform(0, 1, n), "age": rng.uniform(0.67, 1.0, n),
            "muscle": rng.uniform(0, 1, n), "weight": rng.uniform(0, 1, n),
            "height": rng.uniform(0.2, 0.6, n), "proportions": rng.uniform(0, 1, n)}


def t_posed_bodies(model, phenotypes: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (B, V, 3) and bone heads (B, 104, 3) of each body in the T-pose."""
    out = t_posed_output(model, phenotypes)
    return out["vertices"], out["bone_poses"][:, :, :3, 3]


def t_posed_output(model, phenotypes: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """anny's output for each body turned into the T-pose and lifted to stand on z = 0:
    ``vertices`` (B, V, 3) and ``bone_poses`` (B, 104, 4, 4) posed, ``rest_vertices`` and
    ``rest_bone_poses`` of its A-pose rest (in anny's own frame, origin near the pelvis)."""
    import torch

    names = list(model.bone_labels)
    kwargs = {k: torch.tensor(v, dtype=torch.float64) for k, v in phenotypes.items()}
    rest = model(phenotype_kwargs=kwargs)
    fake = dict(rest)
    fake["bone_poses"] = rest["rest_bone_poses"]
    params = model.get_pose_parameterization(fake, "local-ref").clone()

    def pose():
        out = model(pose_parameters=params, phenotype_kwargs=kwargs,
                    pose_parameterization="local-ref")
        return out, out["bone_poses"].numpy()

    for side, outward in (("L", np.array([1.0, 0, 0])), ("R", np.array([-1.0, 0, 0]))):
        upper, lower = names.index(f"upperarm01.{side}"), names.index(f"lowerarm01.{side}")
        wrist = names.index(f"wrist.{side}")
        _, poses = pose()
        lifts = []
        for b in range(len(poses)):  # upper arm: turn about its head, in world axes
            lift = _align(poses[b, lower, :3, 3] - poses[b, upper, :3, 3], outward)
            block = params[b, upper].numpy().copy()
            block[:3, :3] = lift @ block[:3, :3]
            params[b, upper] = torch.tensor(block)
            lifts.append(lift)
        _, poses = pose()
        for b in range(len(poses)):  # forearm: its rotation lives in the turned parent frame
            straighten = _align(poses[b, wrist, :3, 3] - poses[b, lower, :3, 3], outward)
            block = params[b, lower].numpy().copy()
            block[:3, :3] = lifts[b].T @ straighten @ lifts[b] @ block[:3, :3]
            params[b, lower] = torch.tensor(block)
    out, poses = pose()
    # stand each body on the floor (z = 0), as pfmocap's rest poses do
    vertices = out["vertices"].numpy().copy()
    lift = -vertices[:, :, 2].min(axis=1)
    vertices[:, :, 2] += lift[:, None]
    poses = poses.copy()
    poses[:, :, 2, 3] += lift[:, None]
    return {"vertices": vertices, "bone_poses": poses,
            "rest_vertices": out["rest_vertices"].numpy(),
            "rest_bone_poses": out["rest_bone_poses"].numpy()}


def bone_owners(model) -> np.ndarray:
    """For each of anny's bones, the standard joint it is folded into (its nearest mapped
    ancestor, or itself)."""
    names = list(model.bone_labels)
    parents = np.asarray(model.bone_parents)
    mapped = {names.index(bone): STANDARD_JOINTS.index(joint)
              for joint, bone in JOINT_BONES.items()}
    owner = np.empty(len(names), dtype=int)
    for bone in range(len(names)):
        b = bone
        while b not in mapped:
            b = parents[b]
            if b < 0:
                raise RuntimeError(f"anny bone {names[bone]} has no mapped ancestor")
        owner[bone] = mapped[b]
    return owner


def posed_like_pfmocap(model, phenotypes: dict[str, np.ndarray],
                       skinning: np.ndarray) -> np.ndarray:
    """anny's own posed mesh (B, V, 3) for pfmocap's skinning transforms (B, 21, 4, 4).

    Every anny bone moves with the standard joint it is folded into: its world pose
    is that joint's transform from the T-pose (G G⁰⁻¹) applied to its T-posed pose,
    given to anny in its "world" parameterisation; anny then skins its own mesh.
    """
    import torch

    t_posed = t_posed_output(model, phenotypes)["bone_poses"]
    owner = bone_owners(model)
    world = np.einsum("bnij,bnjk->bnik", skinning[:, owner], t_posed)
    kwargs = {k: torch.tensor(v, dtype=torch.float64) for k, v in phenotypes.items()}
    out = model(pose_parameters=torch.tensor(world), phenotype_kwargs=kwargs,
                pose_parameterization="world")
    return out["vertices"].numpy()


def fold_skin_weights(model, n_keep: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """Weights (V, n_keep) and joint indices of the standard skeleton, from anny's 104 bones
    (at most 6 standard joints influence one vertex, so 6 slots lose nothing)."""
    owner = bone_owners(model)
    weights = model.vertex_bone_weights.numpy()
    bones = model.vertex_bone_indices.numpy()
    folded = np.zeros((weights.shape[0], len(STANDARD_JOINTS)))
    np.add.at(folded, (np.repeat(np.arange(weights.shape[0]), weights.shape[1]),
                       owner[bones].reshape(-1)), weights.reshape(-1))
    order = np.argsort(-folded, axis=1)[:, :n_keep]
    kept = np.take_along_axis(folded, order, axis=1)
    kept /= kept.sum(axis=1, keepdims=True)
    order[kept == 0] = 0
    return kept, order


def slot_offsets(model, out: dict[str, np.ndarray], slot_joints: np.ndarray,
                 slot_weights: np.ndarray) -> np.ndarray:
    """Where each skin slot's joint puts the T-posed vertex, minus the vertex: (B, V, S, 3).

    anny poses its A-pose rest by LBS over its own bones, and T-posing turns the bones
    of one standard joint differently from another's (the upper arm is lifted, the
    spine is not). A vertex skinned by several joints is therefore a different point
    for each of them: pᵥₖ = Σ_{b ∈ joint k} w_b A_b vᴬ / Wᵥₖ, with A_b = B_b B⁰_b⁻¹.
    pfmocap skins pᵥₖ = vᵥ + dᵥₖ per slot, which makes its posing equal to anny's
    (plain LBS from the T-posed vertex alone is off by up to 16 mm in the armpits).
    """
    owner = bone_owners(model)
    weights = model.vertex_bone_weights.numpy()
    bones = model.vertex_bone_indices.numpy()
    n_vertices, n_slots = slot_joints.shape
    # the slot of each anny influence: where its owner sits among the vertex's slots
    matches = (owner[bones][:, :, None] == slot_joints[:, None, :]) & (slot_weights[:, None, :] > 0)
    slot_of = np.argmax(matches, axis=2)
    transforms = out["bone_poses"] @ np.linalg.inv(out["rest_bone_poses"])
    rest = out["rest_vertices"]
    points = np.zeros((len(rest), n_vertices, n_slots, 3))
    for i in range(bones.shape[1]):
        bone = transforms[:, bones[:, i]]
        moved = np.einsum("bvij,bvj->bvi", bone[..., :3, :3], rest) + bone[..., :3, 3]
        np.add.at(points, (slice(None), np.arange(n_vertices), slot_of[:, i]),
                  weights[None, :, i, None] * moved)
    total = np.where(slot_weights > 0, slot_weights, 1.0)
    points /= total[None, :, :, None]
    offsets = points - out["vertices"][:, :, None, :]
    return np.where(slot_weights[None, :, :, None] > 0, offsets, 0.0)


def tracking_proxy(vertices: np.ndarray, faces: np.ndarray,
                   triangles: int = 3000) -> tuple[np.ndarray, np.ndarray]:
    """A decimated copy of the outer surface for fast likelihoods: quadric decimation
    (fast-simplification) to about ``triangles`` triangles, each new vertex snapped to the
    nearest vertex of the full mesh, so that the proxy is a subset of the full mesh's
    vertices (it follows the shape and the skinning exactly). Returns the subset's vertex
    indices and its faces (indices into the subset)."""
    import fast_simplification
    from scipy.spatial import cKDTree

    from pfmocap.body.needle import outer_surface

    outer = outer_surface(faces)
    decimated, decimated_faces = fast_simplification.simplify(
        vertices.astype(np.float32), outer.astype(np.int32),
        target_reduction=1 - triangles / len(outer))
    snapped = cKDTree(vertices).query(decimated)[1][decimated_faces]
    snapped = snapped[(snapped[:, 0] != snapped[:, 1]) & (snapped[:, 1] != snapped[:, 2])
                      & (snapped[:, 0] != snapped[:, 2])]
    subset, proxy_faces = np.unique(snapped, return_inverse=True)
    return subset.astype(np.int32), proxy_faces.reshape(-1, 3).astype(np.int32)


def add_tracking_proxy(path: Path) -> None:
    """Add (or replace) the tracking proxy of an existing model file."""
    with np.load(path) as data:
        arrays = {name: data[name] for name in data.files}
    subset, faces = tracking_proxy(arrays["mean_vertices"].astype(np.float64),
                                   arrays["faces"])
    arrays.update(proxy_vertices=subset, proxy_faces=faces)
    temporary = path.with_name(path.stem + ".partial.npz")
    np.savez_compressed(temporary, **arrays)
    temporary.replace(path)
    print(f"tracking proxy: {len(faces)} triangles on {len(subset)} vertices; wrote {path} "
          f"({path.stat().st_size / 1e6:.2f} MB)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", type=int, default=1200)
    parser.add_argument("--test", type=int, default=200)
    parser.add_argument("--max-error-mm", type=float, default=5.0)
    parser.add_argument("--max-components", type=int, default=60)
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--fixture", type=Path, default=None,
                        help="write the test fixture of anny meshes here (after building)")
    parser.add_argument("--proxy-only", action="store_true",
                        help="only (re)build the tracking proxy of the existing --out file")
    args = parser.parse_args()
    if args.fixture is not None:
        write_fixture(args.fixture)
        return
    if args.proxy_only:
        add_tracking_proxy(args.out)
        return

    import anny

    start = time.perf_counter()
    model = anny.Anny()
    names = list(model.bone_labels)
    joint_bones = [names.index(JOINT_BONES[j]) for j in STANDARD_JOINTS]
    weights, weight_joints = fold_skin_weights(model)
    blended = (weights > 0) & ((weights > 0).sum(axis=1, keepdims=True) > 1)
    offset_slots = np.flatnonzero(blended.reshape(-1))  # flat v·S + k of the blended slots
    rng = np.random.default_rng(args.seed)
    vertices, joints, offsets = [], [], []
    total = args.train + args.test
    for first in range(0, total, 50):
        batch = sample_phenotypes(rng, min(50, total - first))
        out = t_posed_output(model, batch)
        vertices.append(out["vertices"].astype(np.float64))
        joints.append(out["bone_poses"][:, joint_bones][..., :3, 3])
        slot = slot_offsets(model, out, weight_joints, weights)
        offsets.append(slot.reshape(len(slot), -1, 3)[:, offset_slots])
        elapsed = time.perf_counter() - start
        print(f"  bodies {first + len(slot)}/{total}  ({elapsed:.0f} s)", flush=True)
    vertices, joints = np.concatenate(vertices), np.concatenate(joints)
    offsets = np.concatenate(offsets)
    train_v, test_v = vertices[:args.train], vertices[args.train:]
    train_j, test_j = joints[:args.train], joints[args.train:]

    mean = train_v.mean(axis=0)
    centred = (train_v - mean).reshape(args.train, -1)
    _, singular, basis = np.linalg.svd(centred, full_matrices=False)
    sd = singular / np.sqrt(args.train - 1)
    test_centred = (test_v - mean).reshape(args.test, -1)
    chosen = None
    for k in range(1, args.max_components + 1):
        coefficients = test_centred @ basis[:k].T
        error = np.linalg.norm((coefficients @ basis[:k] - test_centred).reshape(args.test, -1, 3),
                               axis=-1)
        if error.max() * 1000 < args.max_error_mm:
            chosen = k
            break
    if chosen is None:
        raise SystemExit(f"no K ≤ {args.max_components} reproduces the held-out bodies within "
                         f"{args.max_error_mm} mm")
    k = chosen
    betas = centred @ basis[:k].T / sd[:k]  # training shapes in units of standard deviation
    components = (basis[:k] * sd[:k, None]).reshape(k, -1, 3)  # vertices per unit β
    design = np.hstack([np.ones((args.train, 1)), betas])
    solution, *_ = np.linalg.lstsq(design, train_j.reshape(args.train, -1), rcond=None)
    joint_mean = solution[0].reshape(-1, 3)
    joint_components = solution[1:].reshape(k, -1, 3)
    test_betas = test_centred @ basis[:k].T / sd[:k]
    joint_error = np.linalg.norm(joint_mean + np.einsum("nk,kjc->njc", test_betas,
                                                         joint_components) - test_j, axis=-1)
    solution, *_ = np.linalg.lstsq(design, offsets[:args.train].reshape(args.train, -1),
                                   rcond=None)
    offset_mean = solution[0].reshape(-1, 3)
    offset_components = solution[1:].reshape(k, -1, 3)
    offset_error = np.linalg.norm(offset_mean + np.einsum("nk,kjc->njc", test_betas,
                                                          offset_components)
                                  - offsets[args.train:], axis=-1)
    faces = model.get_triangular_faces().numpy().astype(np.int32)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        args.out, mean_vertices=mean.astype(np.float32), components=components.astype(np.float32),
        joint_mean=joint_mean.astype(np.float32),
        joint_components=joint_components.astype(np.float32), faces=faces,
        skin_weights=weights.astype(np.float32), skin_joints=weight_joints.astype(np.int8),
        offset_slots=offset_slots.astype(np.int32), offset_mean=offset_mean.astype(np.float32),
        offset_components=offset_components.astype(np.float32),
        joint_names=np.array(STANDARD_JOINTS), source=np.array("anny 0.6.2 (NAVER LABS, "
                                                                "Apache-2.0; MakeHuman data, CC0)"))
    add_tracking_proxy(args.out)
    size = args.out.stat().st_size / 1e6
    print(f"components kept: {k} (of {len(sd)}); held-out vertex error max "
          f"{error.max() * 1000:.2f} mm, mean {error.mean() * 1000:.3f} mm")
    print(f"held-out joint error from the regression: max {joint_error.max() * 1000:.2f} mm, "
          f"mean {joint_error.mean() * 1000:.3f} mm")
    print(f"blended skin slots: {len(offset_slots)}; their offsets reach "
          f"{np.linalg.norm(offsets, axis=-1).max() * 1000:.1f} mm; held-out error of their "
          f"regression: max {offset_error.max() * 1000:.3f} mm")
    print(f"variance explained by {k} components: {np.sum(sd[:k]**2) / np.sum(sd**2):.6f}")
    print(f"wrote {args.out} ({size:.2f} MB) in {time.perf_counter() - start:.0f} s")


def fixture_states(layout, rng: np.random.Generator) -> np.ndarray:
    """Two poses of the standard skeleton: a hand-set one (elbow, shoulder, spine twist,
    hip, knee) and a random one within the limits."""
    states = np.zeros((2, layout.size))
    for name, angle in (("l_elbow.flex", 60), ("r_shoulder.y", -50), ("l_shoulder.z", 30),
                        ("spine.z", 20), ("thorax.x", 15), ("l_hip.x", -40),
                        ("l_knee.flex", 70), ("pelvis.rz", 30)):
        states[0, layout.index(name)] = np.radians(angle)
    states[1] = np.clip(rng.normal(0.0, 0.35, layout.size), layout.lower, layout.upper)
    states[1, :3] = (0.1, -0.2, 0.05)
    return states


def write_fixture(path: Path, n: int = 3, seed: int = 77) -> None:
    """A few held-out anny bodies for the default tests (no torch needed there): their
    T-posed meshes and joints, and anny's own meshes in two poses of pfmocap's skeleton,
    posed through the shipped model's skinning transforms for the fitted shape."""
    import anny

    from pfmocap.body import load_body_model

    model = anny.Anny()
    ours = load_body_model("pca")
    names = list(model.bone_labels)
    rng = np.random.default_rng(seed)
    phenotypes = sample_phenotypes(rng, n)
    vertices, heads = t_posed_bodies(model, phenotypes)
    states = fixture_states(ours.skeleton.layout, rng)
    basis = ours.components.reshape(ours.n_shape, -1)
    posed = []
    for b in range(n):
        beta, *_ = np.linalg.lstsq(basis.T, (vertices[b] - ours.mean_vertices).reshape(-1),
                                   rcond=None)
        one = {k: np.repeat(v[b:b + 1], len(states)) for k, v in phenotypes.items()}
        posed.append(posed_like_pfmocap(model, one, ours.skinning_transforms(beta, states)))
    joint_bones = [names.index(JOINT_BONES[j]) for j in STANDARD_JOINTS]
    np.savez_compressed(path, vertices=vertices.astype(np.float32),
                        joints=heads[:, joint_bones].astype(np.float32),
                        states=states, posed_vertices=np.array(posed, dtype=np.float32),
                        **{f"phenotype_{k}": v for k, v in phenotypes.items()})
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()

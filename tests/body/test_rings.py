"""Ring chains: the links join frusta that share a ring, within a segment and from each
segment to the one its bone points to."""

import numpy as np

from pfmocap.body import load_body_model
from pfmocap.body.rings import LinearRings, link_quads, outline_quads


def test_links_join_frusta_that_share_a_ring():
    model = load_body_model("pca")
    chain = model.ring_chain(model.default_shape())
    links = chain.links
    assert links.shape[1] == 2 and len(links) > 0
    within = chain.joints[links[:, 0]] == chain.joints[links[:, 1]]
    # within a segment the two frusta have the very same ring in the same frame
    np.testing.assert_array_equal(chain.rings[links[within, 0], 1],
                                  chain.rings[links[within, 1], 0])
    # every frustum but each segment's first is linked from the one before it
    firsts = np.flatnonzero(np.r_[True, chain.joints[1:] != chain.joints[:-1]])
    assert within.sum() == chain.n_frusta - len(firsts)
    # across joints: the parent's last frustum to the child's first
    parents = model.skeleton.parents
    for p, q in links[~within]:
        assert parents[chain.joints[q]] == chain.joints[p]
        assert q in firsts and (p + 1 == chain.n_frusta or p + 1 in firsts)


def test_link_quads_run_between_the_two_chords():
    corners = np.arange(2 * 4 * 3, dtype=float).reshape(2, 4, 3)
    quad = link_quads(corners, np.array([[0, 1]]))[0]
    # first's ring-1 low and high, second's ring-0 low and high
    np.testing.assert_array_equal(quad, [corners[0, 1], corners[1, 0], corners[1, 3],
                                         corners[0, 2]])


def test_linear_rings_keep_the_links():
    model = load_body_model("pca")
    rings = LinearRings(model, 3)
    beta = model.default_shape()
    beta[:3] = [0.5, -1.0, 0.2]
    np.testing.assert_array_equal(rings.at(beta).links, model.ring_chain(beta).links)


def test_rings_linearised_about_a_shape_are_exact_there_and_near_it():
    """About β₀ the chain is β₀'s own; a small step away, nearer the exact rings than the
    chain linearised about the mean is."""
    model = load_body_model("pca")
    about = model.default_shape()
    about[:3] = [1.2, -0.8, 0.6]
    local = LinearRings(model, 3, about=about, step=0.3)
    exact = model.ring_chain(about)
    np.testing.assert_array_equal(local.at(about).rings, exact.rings)
    np.testing.assert_array_equal(local.at(about).centres, exact.centres)
    near = about.copy()
    near[:3] += [0.25, -0.2, 0.15]
    truth = model.ring_chain(near).rings
    local_error = np.abs(local.at(near).rings - truth).max()
    global_error = np.abs(LinearRings(model, 3).at(near).rings - truth).max()
    print(f"ring points off by {1000 * local_error:.2f} mm about β₀, "
          f"{1000 * global_error:.2f} mm about the mean")
    assert local_error < 0.5 * global_error


def test_outline_and_link_corners_lie_on_the_rings():
    """Each outline corner is its ring centre moved along m by the ring's extreme reach,
    so a link's corners lie within the shared ring's reach of its centre."""
    model = load_body_model("pca")
    beta = model.default_shape()
    chain = model.ring_chain(beta)
    transforms, _ = model.skeleton_for(beta).forward_kinematics(
        model.skeleton_for(beta).rest_state(1))
    points, centres = chain.posed(transforms)
    corners = outline_quads(points[0], centres[0], np.array([0.3, -4.0, 1.2]))
    quads = link_quads(corners, chain.links)
    radius = np.linalg.norm(points[0] - centres[0][:, :, None], axis=-1).max(axis=-1)
    for (p, q), quad in zip(chain.links, quads, strict=True):
        assert np.linalg.norm(quad[0] - centres[0, p, 1]) <= radius[p, 1] + 1e-9
        assert np.linalg.norm(quad[1] - centres[0, q, 0]) <= radius[q, 0] + 1e-9


def test_the_links_within_a_segment_share_their_ring():
    model = load_body_model("pca")
    chain = model.ring_chain(model.default_shape())
    within = chain.joints[chain.links[:, 0]] == chain.joints[chain.links[:, 1]]
    np.testing.assert_array_equal(chain.shared_links(), within)
    np.testing.assert_array_equal(LinearRings(model, 4).at(np.full(4, 0.7)).shared_links(),
                                  within)


def test_shared_rings_take_one_chord():
    """Two frusta sharing a ring, bent and seen off-axis: with the ring shared both
    outlines end on the same chord, of the ring's own reach along the mean direction."""
    angles = 2 * np.pi * np.arange(8) / 8

    def ring(z, r):
        return np.stack([r * np.cos(angles), r * np.sin(angles), np.full(8, z)], axis=1)

    lean = np.array([0.3, 0.2, 1.0])
    rings = np.array([[ring(0.0, 0.1), ring(1.0, 0.12)],
                      [ring(1.0, 0.12), ring(1.0, 0.12) + 0.8 * lean]])
    centres = rings.mean(axis=2)
    eye = np.array([1.5, -6.0, 0.8])
    apart = outline_quads(rings, centres, eye)
    joined = outline_quads(rings, centres, eye, np.array([[0, 1]]))
    assert np.linalg.norm(apart[0, 1] - apart[1, 0]) > 1e-3  # the chords differ
    np.testing.assert_allclose(joined[0, 1], joined[1, 0], atol=1e-12)
    np.testing.assert_allclose(joined[0, 2], joined[1, 3], atol=1e-12)
    np.testing.assert_allclose(joined[0, 0], apart[0, 0])  # the far rings keep their own
    np.testing.assert_allclose(joined[1, 2], apart[1, 2])

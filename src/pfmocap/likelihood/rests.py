"""The rest of the body drawn once.

Poses alike but in one part — a limb searched by the initialiser, a group of joints
annealed by the tracker's partitioned sampling — share the silhouette of everything else:
the silhouette kernel (:mod:`pfmocap.likelihood.silhouette_edge`) draws that rest once and
each pose's moving frusta on it. The scores are those of every pose drawn whole, to the
bit (the quadrilaterals' pixels are set by OR, in any order).

:func:`moving_part` says which frusta and links each pose must draw: the frusta on joints
that move, and their linked neighbours (a ring-sharing neighbour's chord follows the
moving frustum's direction; a link's quadrilateral needs both ends' corners).
:class:`Rests` keeps the rests drawn in a block of scores by the exact transforms of the
joints they hang on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: the largest share of the frusta a moving part may hold for drawing the rest once to pay
MOVING_SHARE = 0.6
#: memory the rests of a block may take, bytes (at level 2, 16 KB a rest on four cameras)
RESTS_BYTES = 64 * 2 ** 20


@dataclass(frozen=True)
class MovingPart:
    """The ring chain's frusta reordered, those drawn each pose first (``n_drawn`` of
    them), then those sharing a ring with one of them (whose directions their chords
    take: ``n_directed`` in all): ``order`` (P,) the chain's frusta in that order,
    ``shared`` and ``links`` the chain's ring-sharing pairs and quadrilateral links in the
    new numbering; ``moving`` the quadrilaterals drawn each pose, ``resting`` the rest's
    (as the kernel numbers them: k < P a frustum, else link k − P). The kernel's loops
    over frusta vectorise only from the first, hence the order."""

    order: np.ndarray
    n_drawn: int
    n_directed: int
    shared: np.ndarray
    links: np.ndarray
    moving: np.ndarray
    resting: np.ndarray

    def chain(self, joints: np.ndarray, rings: np.ndarray, centres: np.ndarray
              ) -> tuple[np.ndarray, ...]:
        """The kernel's ring-chain arguments in this order: (joints, rings, centres,
        shared, links)."""
        o = self.order
        return (np.ascontiguousarray(joints[o]), np.ascontiguousarray(rings[o]),
                np.ascontiguousarray(centres[o]), self.shared, self.links)


def moving_part(moved: np.ndarray, shared: np.ndarray, links: np.ndarray
                ) -> MovingPart | None:
    """The part drawn each pose, from ``moved`` (P,): the frusta whose joint moves, with
    ``shared`` (S, 2) the chain's ring-sharing pairs and ``links`` (L, 2) its links drawn
    as quadrilaterals between frusta. None where it would not pay (over MOVING_SHARE)."""
    n_frusta = len(moved)
    changed = moved.copy()  # the frusta whose corners move
    changed[shared[moved[shared].any(axis=1)].ravel()] = True
    link_moves = changed[links].any(axis=1)
    drawn = changed.copy()  # and those whose corners a moving link needs
    drawn[links[link_moves].ravel()] = True
    if drawn.sum() > MOVING_SHARE * n_frusta:
        return None
    partners = np.zeros(n_frusta, dtype=bool)  # a drawn chord's direction is their mean
    partners[shared[drawn[shared].any(axis=1)].ravel()] = True
    partners &= ~drawn
    order = np.r_[np.flatnonzero(drawn), np.flatnonzero(partners),
                  np.flatnonzero(~drawn & ~partners)]
    number = np.empty(n_frusta, dtype=np.int64)
    number[order] = np.arange(n_frusta)
    n_drawn = int(drawn.sum())
    new_links = np.ascontiguousarray(number[links]).reshape(-1, 2)
    frusta = np.arange(n_frusta)
    return MovingPart(order, n_drawn, n_drawn + int(partners.sum()),
                      np.ascontiguousarray(number[shared]).reshape(-1, 2), new_links,
                      np.r_[frusta[:n_drawn], n_frusta + np.flatnonzero(link_moves)],
                      np.r_[frusta[n_drawn:], n_frusta + np.flatnonzero(~link_moves)])


class Rests:
    """The rests drawn in a block of scores (the kernel's ``still`` (K, C, rows, words) and
    ``boxes`` (K, C, 4)), each under the transforms of the joints ``still_joints`` it hangs
    on, compared exactly."""

    def __init__(self, still_joints: np.ndarray, part: MovingPart,
                 picture: tuple[int, int, int], has_mask: np.ndarray) -> None:
        self.still_joints, self.part, self.picture = still_joints, part, picture
        self.has_mask = has_mask.copy()  # a camera without a mask draws no rest
        self.capacity = max(1, RESTS_BYTES // (8 * int(np.prod(picture))))
        self.still = np.zeros((0, *picture), dtype=np.uint64)
        self.boxes = np.zeros((0, picture[0], 4))
        self.keys = np.zeros((0, 12 * len(still_joints)))
        self._slot_of: dict[int, int] = {}
        weights = np.random.default_rng(0).integers(1, 2 ** 63, self.keys.shape[1],
                                                    dtype=np.uint64)
        self._weights = weights | np.uint64(1)  # odd: a hash of the key's bits

    def slots(self, transforms: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Each pose's rest (N,) and the poses (M,) whose rest is new, one a rest (its slot
        cleared, to be drawn); None where the rests do not fit or two keys share a hash."""
        keys = np.ascontiguousarray(transforms[:, self.still_joints, :3, :],
                                    dtype=np.float64).reshape(len(transforms), -1)
        hashes = (keys.view(np.uint64) * self._weights).sum(axis=1)
        unique, first, inverse = np.unique(hashes, return_index=True, return_inverse=True)
        known = [self._slot_of.get(int(h), -1) for h in unique]
        fresh = [i for i, slot in enumerate(known) if slot < 0]
        if len(self._slot_of) + len(fresh) > self.capacity:  # start again
            if len(unique) > self.capacity:
                return None
            self._slot_of.clear()
            known, fresh = [-1] * len(unique), list(range(len(unique)))
        self._grow(len(self._slot_of) + len(fresh))
        for i in fresh:
            known[i] = self._slot_of[int(unique[i])] = len(self._slot_of)
        slot_of_unique = np.array(known, dtype=np.int64)
        new_slots = slot_of_unique[fresh]
        self.keys[new_slots] = keys[first[fresh]]
        self.still[new_slots] = 0
        slots = slot_of_unique[inverse.ravel()]
        if not np.array_equal(self.keys[slots], keys):  # a hash shared by two keys
            self._slot_of.clear()
            return None
        return slots, first[fresh]

    def _grow(self, size: int) -> None:
        if size <= len(self.still):
            return
        size = min(self.capacity, max(size, 2 * len(self.still)))
        for name in ("still", "boxes", "keys"):
            old = getattr(self, name)
            grown = np.zeros((size, *old.shape[1:]), dtype=old.dtype)
            grown[:len(old)] = old
            setattr(self, name, grown)

"""Bit-packed rows: packing round trips, LLVM's bit counts against Python's, spans."""

import numba
import numpy as np

from pfmocap.vision.bits import (
    pack_rows,
    popcount,
    set_span,
    trailing_zeros,
    unpack_rows,
    words_for,
)


def test_packing_round_trips_and_leaves_the_margins_zero():
    rng = np.random.default_rng(0)
    for width in (1, 63, 64, 65, 130, 164):
        picture = rng.random((3, 7, width)) > 0.5
        packed = pack_rows(picture)
        assert packed.shape == (3, 7, words_for(width)) and packed.dtype == np.uint64
        np.testing.assert_array_equal(unpack_rows(packed, width), picture)
        assert not packed[..., 0].any() and not packed[..., -1].any()
        # pixel x is bit x % 64 of word x // 64 + 1
        y, x = (int(v) for v in np.argwhere(picture[0])[0])
        assert int(packed[0, y, x // 64 + 1]) >> (x % 64) & 1


@numba.njit
def _counts(words):
    ones, zeros = np.zeros(len(words), np.int64), np.zeros(len(words), np.int64)
    for i in range(len(words)):
        ones[i], zeros[i] = popcount(words[i]), trailing_zeros(words[i])
    return ones, zeros


def test_popcount_and_trailing_zeros_agree_with_python():
    words = np.array([0, 1, 6, 2**63, 2**64 - 1, 12345678901234567890, 2**40 + 2**7],
                     dtype=np.uint64)
    ones, zeros = _counts(words)
    assert list(ones) == [bin(int(w)).count("1") for w in words]
    assert list(zeros) == [64 if w == 0 else (int(w) & -int(w)).bit_length() - 1 for w in words]


@numba.njit
def _spans(rows, spans):
    for i in range(len(spans)):
        set_span(rows, spans[i, 0], spans[i, 1], spans[i, 2])


def test_spans_set_exactly_their_pixels():
    rng = np.random.default_rng(1)
    width = 200
    first = rng.integers(0, width, 40)
    last = np.minimum(first + rng.integers(0, 150, 40), width - 1)
    spans = np.stack([np.arange(40) % 5, first, last], axis=1)
    rows = np.zeros((5, words_for(width)), np.uint64)
    _spans(rows, spans)
    expected = np.zeros((5, width), bool)
    for y, a, b in spans:
        expected[y, a:b + 1] = True
    np.testing.assert_array_equal(unpack_rows(rows, width), expected)

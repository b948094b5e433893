"""Bit-packed binary pictures: 64 pixels a word, for silhouettes counted a word at a time.

Pixel (x, y) of a picture is bit x % 64 of word x // 64 + 1 of row y; each row has a
word of zeros on either side (so that a word's neighbours can always be read), and
every bit past the picture's width is zero. :func:`pack_rows` and :func:`unpack_rows`
convert from and to boolean pictures; :func:`popcount` and :func:`trailing_zeros` are
LLVM's ``ctpop`` and ``cttz`` for numba.
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

WORD = 64
ONES = np.uint64(0xFFFFFFFFFFFFFFFF)


def words_for(width: int) -> int:
    """Words a packed row of ``width`` pixels takes, the two margin words included."""
    return (width + WORD - 1) // WORD + 2


def pack_rows(picture: np.ndarray) -> np.ndarray:
    """Boolean pictures (..., h, w) → packed rows (..., h, words_for(w)) uint64."""
    picture = np.asarray(picture, dtype=bool)
    *batch, height, width = picture.shape
    padded = np.zeros((*batch, height, (words_for(width) - 2) * WORD), dtype=bool)
    padded[..., :width] = picture
    inner = np.packbits(padded, axis=-1, bitorder="little").view("<u8").astype(np.uint64)
    packed = np.zeros((*batch, height, words_for(width)), dtype=np.uint64)
    packed[..., 1:-1] = inner
    return packed


def unpack_rows(packed: np.ndarray, width: int) -> np.ndarray:
    """Packed rows (..., h, words) → boolean pictures (..., h, width)."""
    inner = np.ascontiguousarray(packed[..., 1:-1]).astype("<u8").view(np.uint8)
    return np.unpackbits(inner, axis=-1, bitorder="little")[..., :width].astype(bool)


@intrinsic
def popcount(typingctx, word):
    """The number of set bits of a uint64."""
    if word != types.uint64:
        return None

    def codegen(context, builder, signature, arguments):
        return builder.ctpop(arguments[0])

    return types.uint64(types.uint64), codegen


@intrinsic
def trailing_zeros(typingctx, word):
    """The index of the lowest set bit of a uint64 (64 for zero)."""
    if word != types.uint64:
        return None

    def codegen(context, builder, signature, arguments):
        return builder.cttz(arguments[0], ir.Constant(ir.IntType(1), 0))

    return types.uint64(types.uint64), codegen


@numba.njit(cache=True, inline="always")
def set_span(rows, y, first, last) -> None:
    """Set pixels ``first`` … ``last`` (0 ≤ first ≤ last) of packed row ``y``."""
    k0, k1 = (first >> 6) + 1, (last >> 6) + 1
    low = ONES << np.uint64(first & 63)
    high = ONES >> np.uint64(63 - (last & 63))
    if k0 == k1:
        rows[y, k0] |= low & high
    else:
        rows[y, k0] |= low
        for k in range(k0 + 1, k1):
            rows[y, k] = ONES
        rows[y, k1] |= high

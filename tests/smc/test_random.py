import numpy as np
import pytest

from pfmocap.smc.random import standard_normal


@pytest.mark.parametrize("bit_generator", [np.random.PCG64, np.random.SFC64, np.random.MT19937])
@pytest.mark.parametrize("shape", [7, (100, 3), (250_000, 4)])
def test_same_numbers_and_state_as_numpy(bit_generator, shape):
    ours, theirs = (np.random.Generator(bit_generator(42)) for _ in range(2))
    a = standard_normal(ours, shape)
    b = theirs.standard_normal(shape)
    assert a.shape == b.shape and np.array_equal(a, b)
    assert np.array_equal(ours.random(5), theirs.random(5))  # the Generator moved on alike


def test_the_stream_moves_on():
    rng = np.random.default_rng(0)
    assert not np.array_equal(standard_normal(rng, 1000), standard_normal(rng, 1000))

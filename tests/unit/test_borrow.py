"""ghvppc._borrow: views without reference counting share their owner's memory."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from ghvppc._borrow import borrow, keep_alive


@njit
def _write_through(a, m):
    v = borrow(a)
    w = borrow(m)
    for k in range(v.shape[0]):
        v[k] = 2.0 * v[k]
    w[1, 2] = v.sum()
    return v.shape[0], w.shape[0], w.shape[1]


@njit
def _local_owner(n):
    own = np.arange(n * 1.0)
    v = borrow(own)
    s = 0.0
    for k in range(v.shape[0]):
        s += v[k]
    keep_alive((own,))
    return s


@njit
def _strided(a):
    return borrow(a[::2]).shape[0]


def test_view_shares_memory_and_shape():
    a = np.arange(5.0)
    m = np.zeros((3, 4))
    assert _write_through(a, m) == (5, 3, 4)
    np.testing.assert_array_equal(a, 2.0 * np.arange(5.0))
    assert m[1, 2] == 20.0
    assert np.count_nonzero(m) == 1


def test_owner_allocated_in_the_function():
    assert _local_owner(1000) == 999 * 1000 / 2


def test_non_contiguous_is_refused():
    with pytest.raises(ValueError, match="C-contiguous"):
        _strided(np.arange(10.0))

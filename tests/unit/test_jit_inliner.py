"""ghvppc._jit.share_scope_copies: numba's inliner copies a callee's scope once per
inlining (not once per block), and inlined code computes what it did."""

from __future__ import annotations

import copy

import numba
import pytest
from numba.core import inline_closurecall as ic

from ghvppc import _jit


@numba.njit(inline="always")
def _branchy(x):
    # several blocks (branches, a loop): each block of the copied IR is one deepcopy
    s = 0.0
    for k in range(3):
        if x > k:
            s += x * k
        else:
            s -= 1.0
    return s


def _caller(x):
    return _branchy(x) + _branchy(x + 1.0)


def _block_copy_memos(monkeypatch) -> list[int | None]:
    """Compile ``_caller`` and return the memo id each copied block was deep-copied with.

    The memo dicts themselves are kept alive until the ids are taken: a memo freed
    after its IR copy lets CPython hand its address (its ``id``) to the next memo,
    and two copies would then look like one (CI saw 3 distinct ids for 4 copies).
    """
    kept: list[dict | None] = []

    class Counting:
        def __getattr__(self, name):
            return getattr(copy, name)

        def deepcopy(self, x, memo=None):
            if type(x).__name__ == "Block":
                kept.append(memo)
            return copy.deepcopy(x, memo)

    monkeypatch.setattr(ic, "copy", Counting())
    fn = numba.njit(_caller)
    for x in (-1.0, 0.5, 2.5):
        assert fn(x) == _branchy.py_func(x) + _branchy.py_func(x + 1.0)
    assert kept, "the inliner copied no block"
    return [None if memo is None else id(memo) for memo in kept]


def test_inlined_blocks_share_one_scope_copy(monkeypatch):
    if numba.__version__.split(".")[:2] != ["0", "68"]:
        pytest.skip("written against numba 0.68's inliner")
    assert _jit.share_scope_copies()
    # this test's function stands in for one of ghvppc's kernels
    monkeypatch.setattr(_jit, "_ours", lambda caller_ir: True)
    memos = _block_copy_memos(monkeypatch)
    assert None not in memos  # every block copied with a memo shared by its IR copy
    # two call sites x two copies each: four IR copies, each with several blocks
    assert 4 <= len(set(memos)) < len(memos)


def test_functions_outside_ghvppc_are_inlined_as_numba_does(monkeypatch):
    # the scope sharing applies to ghvppc's own kernels only: a user's function (this
    # test module's) is inlined by numba's original code, every block copied on its own
    _jit.share_scope_copies()
    assert not _jit._ours(type("IR", (), {"func_id": type("F", (), {"func": _caller})})())
    memos = _block_copy_memos(monkeypatch)
    assert set(memos) == {None}

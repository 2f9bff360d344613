"""Property tests of the metrics: offset invariance, positivity, scaling laws."""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from ghvppc.metrics import compute_metrics

CH = ("alpha", "beta", "mu")
N = 64
T = np.linspace(0.0, 3.0, N)

angles = arrays(
    np.float64,
    (3, N),
    elements=st.floats(-0.3, 0.3, allow_nan=False, allow_infinity=False),
)


def build(actual: np.ndarray, command: np.ndarray, t: np.ndarray = T) -> xr.Dataset:
    data = {}
    for k, ch in enumerate(CH):
        data[ch] = ("time", actual[k])
        data[f"{ch}_cmd"] = ("time", command[k])
        data[f"e_{ch}"] = ("time", actual[k] - command[k])
    return xr.Dataset(data, coords={"time": ("time", t)}, attrs={"termination_reason": "x"})


ERROR_KEYS = ("iae", "ise", "itae", "rms", "max_abs", "ss_error")
STEP = ("alpha", 0.5, 0.1)


def _close(a: object, b: object, tol: float) -> bool:
    if a is None or b is None:
        return a is b
    assert isinstance(a, float | int) and isinstance(b, float | int)
    return math.isclose(a, b, rel_tol=tol, abs_tol=tol)


@settings(max_examples=60, deadline=None)
@given(actual=angles, command=angles, offset=st.floats(-1.0, 1.0))
def test_invariant_to_common_command_offset(
    actual: np.ndarray, command: np.ndarray, offset: float
) -> None:
    m0 = compute_metrics(build(actual, command), step=STEP)
    m1 = compute_metrics(build(actual + offset, command + offset), step=STEP)
    for ch in CH:
        for k in ERROR_KEYS:
            assert _close(m0[f"{ch}.{k}"], m1[f"{ch}.{k}"], 1e-7), (ch, k)
    # crossing/argmax times may flip on 1-ulp ties; the overshoot value may not
    assert _close(m0["alpha.overshoot_pct"], m1["alpha.overshoot_pct"], 1e-6)


@given(actual=angles, command=angles)
@settings(max_examples=60, deadline=None)
def test_integrals_non_negative(actual: np.ndarray, command: np.ndarray) -> None:
    m = compute_metrics(build(actual, command))
    for ch in CH:
        for k in ("iae", "ise", "itae", "rms", "max_abs"):
            v = m[f"{ch}.{k}"]
            assert isinstance(v, float) and v >= 0.0
        assert m[f"{ch}.rms"] <= m[f"{ch}.max_abs"] * (1 + 1e-12) + 1e-15


#: errors for the scaling laws: zero or |e| >= 1e-100 rad.  Below ~1e-154 the squares in
#: ISE/RMS are subnormal (or underflow to 0) and lose relative precision, so a scaling law
#: checked to rel 1e-9 cannot hold there (hypothesis found 3.02e-158); an attitude error of
#: 1e-100 rad is already 90 orders of magnitude below anything the plant resolves.
scalable = arrays(
    np.float64,
    (3, N),
    elements=st.one_of(
        st.just(0.0),
        st.floats(1e-100, 0.3, allow_nan=False, allow_infinity=False),
        st.floats(-0.3, -1e-100, allow_nan=False, allow_infinity=False),
    ),
)


@given(error=scalable, k=st.floats(-20.0, 20.0).filter(lambda v: abs(v) > 1e-3))
@settings(max_examples=60, deadline=None)
def test_error_scaling(error: np.ndarray, k: float) -> None:
    zero = np.zeros_like(error)
    m1 = compute_metrics(build(error, zero))
    mk = compute_metrics(build(k * error, zero))
    for ch in CH:
        for key, p in (("iae", 1), ("itae", 1), ("max_abs", 1), ("rms", 1), ("ise", 2)):
            a, b = m1[f"{ch}.{key}"], mk[f"{ch}.{key}"]
            assert isinstance(a, float) and isinstance(b, float)
            assert b == pytest.approx(abs(k) ** p * a, rel=1e-9, abs=1e-300)
        a, b = m1[f"{ch}.ss_error"], mk[f"{ch}.ss_error"]
        assert isinstance(a, float) and isinstance(b, float)
        assert b == pytest.approx(k * a, rel=1e-9, abs=1e-15)


@given(
    error=angles,
    cut=st.integers(2, N - 1),
)
@settings(max_examples=40, deadline=None)
def test_nan_tail_equals_truncated_run(error: np.ndarray, cut: int) -> None:
    zero = np.zeros_like(error)
    tail = error.copy()
    tail[:, cut:] = np.nan
    m_nan = compute_metrics(build(tail, zero))
    m_cut = compute_metrics(build(error[:, :cut], zero[:, :cut], T[:cut]))
    for ch in CH:
        for key in ERROR_KEYS:
            assert _close(m_nan[f"{ch}.{key}"], m_cut[f"{ch}.{key}"], 1e-12), (ch, key)
    assert m_nan["n_nonfinite"] == N - cut

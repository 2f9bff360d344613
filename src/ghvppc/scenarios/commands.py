"""Piecewise-linear command profiles (data) and their compiled evaluation."""

from __future__ import annotations

from ghvppc._jit import njit


@njit(cache=True, inline="always")
def command_at(t, times, values, out):
    """Piecewise-linear interpolation of each channel's breakpoints at time ``t``.

    ``times`` has shape (n,) (strictly increasing), ``values`` shape (n, 3) in
    rad; before the first / after the last breakpoint the end values hold.
    """
    n = times.shape[0]
    if t <= times[0]:
        for k in range(values.shape[1]):
            out[k] = values[0, k]
        return
    if t >= times[n - 1]:
        for k in range(values.shape[1]):
            out[k] = values[n - 1, k]
        return
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if times[mid] <= t:
            lo = mid
        else:
            hi = mid
    w = (t - times[lo]) / (times[hi] - times[lo])
    for k in range(values.shape[1]):
        out[k] = values[lo, k] + w * (values[hi, k] - values[lo, k])

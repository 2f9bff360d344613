"""Array-level building blocks of the metrics: integrals, interval counting, step metrics.

Everything here works on plain NumPy arrays that have already been restricted to
finite samples (see :mod:`ghvppc.metrics.core`).  The definitions are those of
``docs/metrics.md``:

* integrals use the trapezoid rule on the saved samples;
* indicator durations ("time outside the bounds", "time at the limit") use the
  zero-order-hold convention: sample ``i`` stands for ``[t_i, t_{i+1})``, so the last
  sample contributes no time;
* crossing times are linearly interpolated between the two samples around the
  crossing.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "SETTLING_BAND",
    "count_intervals",
    "error_step_metrics",
    "first_crossing",
    "step_metrics",
    "trapezoid",
    "zoh_duration",
]

FloatArray = NDArray[np.float64]

#: half-width of the settling band, fraction of |step amplitude|
SETTLING_BAND = 0.02
#: rise-time levels, fractions of the step amplitude
RISE_LOW, RISE_HIGH = 0.1, 0.9


def trapezoid(y: ArrayLike, t: ArrayLike) -> float:
    """Trapezoid-rule integral of ``y`` over the (possibly non-uniform) samples ``t``.

    Parameters
    ----------
    y, t : array_like (n,)
        Samples and their times (increasing).

    Returns
    -------
    float
        ``sum_i (t_{i+1} - t_i) (y_i + y_{i+1}) / 2``; ``0.0`` for fewer than two samples.
    """
    ya = np.asarray(y, dtype=np.float64)
    ta = np.asarray(t, dtype=np.float64)
    if ya.size < 2:
        return 0.0
    return float(np.sum(0.5 * (ya[1:] + ya[:-1]) * np.diff(ta)))


def zoh_duration(indicator: ArrayLike, t: ArrayLike) -> float:
    """Time during which a boolean indicator holds, zero-order-hold convention.

    Parameters
    ----------
    indicator : array_like of bool (n,)
        Condition at each sample.
    t : array_like (n,)
        Sample times.

    Returns
    -------
    float
        ``sum_{i < n-1} indicator_i (t_{i+1} - t_i)``.
    """
    ind = np.asarray(indicator, dtype=bool)
    ta = np.asarray(t, dtype=np.float64)
    if ind.size < 2:
        return 0.0
    return float(np.sum(np.diff(ta)[ind[:-1]]))


def count_intervals(indicator: ArrayLike) -> int:
    """Number of maximal runs of consecutive ``True`` samples.

    Parameters
    ----------
    indicator : array_like of bool (n,)
        Condition at each sample.

    Returns
    -------
    int
        Number of rising edges, counting a run that starts at the first sample.
    """
    ind = np.asarray(indicator, dtype=bool)
    if ind.size == 0:
        return 0
    starts = ind[1:] & ~ind[:-1]
    return int(ind[0]) + int(np.count_nonzero(starts))


def first_crossing(t: FloatArray, z: FloatArray, level: float) -> float | None:
    """First time ``z`` reaches ``level`` from below, linearly interpolated.

    Parameters
    ----------
    t, z : ndarray (n,)
        Times and (normalised) response.
    level : float
        Threshold.

    Returns
    -------
    float or None
        ``t[0]`` if ``z[0] >= level``; ``None`` if ``z`` never reaches the level.
    """
    idx = np.flatnonzero(z >= level)
    if idx.size == 0:
        return None
    i = int(idx[0])
    if i == 0:
        return float(t[0])
    z0, z1 = float(z[i - 1]), float(z[i])
    frac = (level - z0) / (z1 - z0) if z1 != z0 else 1.0
    return float(t[i - 1] + frac * (t[i] - t[i - 1]))


def _settling_time(t: FloatArray, dev: FloatArray, band: float) -> float | None:
    """Time at which ``dev`` last leaves (re-enters for good) the band ``dev <= band``."""
    out = np.flatnonzero(dev > band)
    if out.size == 0:
        return float(t[0])
    j = int(out[-1])
    if j == dev.size - 1:
        return None
    d0, d1 = float(dev[j]), float(dev[j + 1])
    frac = (d0 - band) / (d0 - d1) if d0 != d1 else 1.0
    return float(t[j] + frac * (t[j + 1] - t[j]))


def step_metrics(
    t: ArrayLike,
    y: ArrayLike,
    y_cmd: ArrayLike,
    *,
    t_step: float,
    amplitude: float,
    band: float = SETTLING_BAND,
) -> dict[str, float | None]:
    """Overshoot, peak, rise and settling time of a step response.

    Parameters
    ----------
    t : array_like (n,)
        Finite sample times, increasing.
    y, y_cmd : array_like (n,)
        Response (actual angle) and (prefiltered) command at ``t``, rad.
    t_step : float
        Time of the step, s.
    amplitude : float
        Signed step amplitude, rad.
    band : float
        Settling band half-width as a fraction of ``|amplitude|``.

    Returns
    -------
    dict
        ``overshoot_pct``, ``peak_time``, ``rise_time``, ``settling_time`` (times in s
        measured from ``t_step``); ``None`` where undefined (zero amplitude, no sample
        after the step, level never reached, never settled).

    Notes
    -----
    With ``y_f`` the final command value (last sample) and ``y_0 = y_f - amplitude``,
    the normalised response is ``z = (y - y_0) / amplitude`` (sign-aware: ``z`` rises
    from 0 to 1 for steps of either sign).  Only samples with ``t >= t_step`` count.
    """
    out: dict[str, float | None] = {
        "overshoot_pct": None,
        "peak_time": None,
        "rise_time": None,
        "settling_time": None,
    }
    ta = np.asarray(t, dtype=np.float64)
    ya = np.asarray(y, dtype=np.float64)
    ca = np.asarray(y_cmd, dtype=np.float64)
    if ta.size == 0 or amplitude == 0.0 or not math.isfinite(amplitude):
        return out
    y_final = float(ca[-1])
    y_zero = y_final - amplitude
    after = ta >= t_step
    if not np.any(after):
        return out
    ts = ta[after]
    z = (ya[after] - y_zero) / amplitude
    k = int(np.argmax(z))
    out["overshoot_pct"] = 100.0 * max(0.0, float(z[k]) - 1.0)
    out["peak_time"] = float(ts[k] - t_step)
    t10 = first_crossing(ts, z, RISE_LOW)
    t90 = first_crossing(ts, z, RISE_HIGH)
    if t10 is not None and t90 is not None:
        out["rise_time"] = t90 - t10
    t_settle = _settling_time(ts, np.abs(z - 1.0), band)
    if t_settle is not None:
        out["settling_time"] = t_settle - t_step
    return out


def error_step_metrics(
    t: ArrayLike,
    e: ArrayLike,
    *,
    t_step: float,
    amplitude: float,
    band: float = SETTLING_BAND,
) -> dict[str, float | None]:
    """Step metrics of the control error against the prefiltered command (paper Fig. 7).

    Parameters
    ----------
    t : array_like (n,)
        Finite sample times, increasing.
    e : array_like (n,)
        Control error ``e = y - y_cmd``, actual minus **prefiltered** command, rad.
    t_step : float
        Time of the raw step, s.
    amplitude : float
        Signed raw step amplitude ``A``, rad.
    band : float
        Settling band half-width as a fraction of ``|A|``.

    Returns
    -------
    dict
        ``err_overshoot_pct``: ``100 max(0, max_{t >= t_s} sgn(A) e) / |A|``, the largest
        excursion of the response *past the prefiltered command* in the direction of the
        step, % of ``|A|``; ``err_settling_time``: last time ``|e|`` comes back inside
        ``band |A|`` for good (interpolated), minus ``t_s`` (0 if never outside,
        ``None`` if outside at the last sample); ``err_itae``:
        ``int_{t >= t_s} (t - t_s) |e| / |A| dt``, s^2 (normalised by the step, so
        comparable across amplitudes).  All ``None`` for a zero amplitude or no sample
        at or after the step.
    """
    out: dict[str, float | None] = {
        "err_overshoot_pct": None,
        "err_settling_time": None,
        "err_itae": None,
    }
    ta = np.asarray(t, dtype=np.float64)
    ea = np.asarray(e, dtype=np.float64)
    if ta.size == 0 or amplitude == 0.0 or not math.isfinite(amplitude):
        return out
    after = ta >= t_step
    if not np.any(after):
        return out
    ts = ta[after]
    z = ea[after] / abs(amplitude)
    ahead = z if amplitude > 0.0 else -z
    out["err_overshoot_pct"] = 100.0 * max(0.0, float(np.max(ahead)))
    t_settle = _settling_time(ts, np.abs(z), band)
    if t_settle is not None:
        out["err_settling_time"] = t_settle - t_step
    out["err_itae"] = trapezoid((ts - t_step) * np.abs(z), ts)
    return out

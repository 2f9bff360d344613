"""Tuning objectives: one number per simulated run, smaller is better (``docs/tuning.md``).

Every objective is computed from the run's saved series (the
:class:`xarray.Dataset` of :meth:`SimulationResult.to_xarray`).  The error is
the *control error against the prefiltered command*, ``e_X = X - X_cmd`` (the
variables ``e_alpha``, ``e_beta``, ``e_mu``): the quantity the paper's Fig. 7
plots and on which its comparative claims are judged.  With ``A`` the step
amplitude (rad; 1 deg when the scenario has no step) and ``z = e / |A|``:

``step-error`` (default)::

    J = sum_X int_{t_s}^{T} (t - t_s) |z_X| dt           ITAE of the normalised errors
      + W_OS  * max(0, max_{t >= t_s} sign(A) e_step / |A|)   error overshoot (fraction)
      + W_SAT * (time any surface is at its amplitude or rate limit, s)
      + W_ACT * sum_S int (delta_S' / 10 rad/s)^2 dt     surface activity

``itae``: the ITAE term alone.  ``legacy-alpha``: the objective of the former
``tools/tune_pid.py`` (ITAE of the step channel, ``20 (alpha overshoot vs the final
value)^2``, ``0.5`` per second saturated, ``1e-3`` activity), kept to show what it
rewarded.

A run that does not complete (divergence, health limit, non-finite state) scores
``FAIL_BASE * (2 - t_stop / T)`` (between 1000 and 2000, worse the earlier it
stopped), never an exception, so the sampler learns to avoid the region.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ghvppc.metrics.core import AMPLITUDE_LIMIT_FRACTION, RATE_LIMIT_FRACTION
from ghvppc.metrics.step import error_step_metrics, trapezoid, zoh_duration

__all__ = [
    "DEFAULT_OBJECTIVE",
    "FAIL_BASE",
    "OBJECTIVES",
    "W_ACT",
    "W_OS",
    "W_SAT",
    "RunScore",
    "score_run",
]

#: weight of the error overshoot (fraction of the step): 1 % costs 0.1, the ITAE of a
#: first-order lag of the prefilter's time constant (int t e^{-t/0.3} dt = 0.09 s^2)
W_OS = 10.0
#: weight of the time at an actuator limit, per second (as the former PID tuning)
W_SAT = 0.5
#: weight of the surface activity int (delta'/10 rad/s)^2 dt (as the former PID tuning)
W_ACT = 1e-3
#: score of a run that does not complete: FAIL_BASE * (2 - t_stop / T)
FAIL_BASE = 1000.0
#: normaliser of the errors when the scenario has no command step, rad
NO_STEP_SCALE = math.radians(1.0)

OBJECTIVES: dict[str, str] = {
    "step-error": "ITAE of the errors against the prefiltered command + error overshoot "
    "+ saturation + surface activity",
    "itae": "ITAE of the errors against the prefiltered command only",
    "legacy-alpha": "the former tools/tune_pid.py cost (alpha overshoot vs the final value)",
}
DEFAULT_OBJECTIVE = "step-error"

_CHANNELS = ("alpha", "beta", "mu")
_SURFACES = ("delta_e", "delta_a", "delta_r")
_RATE_SCALE = 10.0


@dataclass(frozen=True)
class RunScore:
    """The objective of one run and the numbers behind it.

    Attributes
    ----------
    value : float
        Objective value (finite).
    completed : bool
        Whether the run completed.
    terms : dict
        Named terms and metrics (plain floats or ``None``): ``itae``,
        ``err_overshoot_pct``, ``err_settling_time`` (s, from the step; the metrics
        module's :func:`~ghvppc.metrics.step.error_step_metrics`), ``err_peak_abs_pct``,
        ``sat_time_s``, ``activity``, ``total_variation_deg``, ``termination``,
        ``termination_time``.
    """

    value: float
    completed: bool
    terms: dict[str, Any]


def _f(ds: Any, name: str) -> NDArray[np.float64] | None:
    if name not in ds.variables:
        return None
    return np.asarray(ds[name].values, dtype=np.float64)


def score_run(ds: Any, info: Mapping[str, Any], objective: str = DEFAULT_OBJECTIVE) -> RunScore:
    """Objective ``objective`` of one run (module docstring; ``docs/tuning.md``).

    Parameters
    ----------
    ds : xarray.Dataset
        The run's series (:meth:`SimulationResult.to_xarray`).
    info : mapping
        :func:`ghvppc.simulate.api.scenario_info` of the run.
    objective : str
        A key of :data:`OBJECTIVES`.
    """
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r} (available: {', '.join(OBJECTIVES)})")
    termination = str(ds.attrs.get("termination_reason", "unknown"))
    t_stop = float(ds.attrs.get("termination_time", math.nan))
    duration = float(info["duration"])
    t = np.asarray(ds["time"].values, dtype=np.float64)
    ch = info.get("step_channel")
    t_s = float(info["step_time"]) if ch is not None else float(t[0])
    amp = math.radians(float(info["step_size_deg"])) if ch is not None else NO_STEP_SCALE
    scale = abs(amp)
    terms: dict[str, Any] = {"termination": termination, "termination_time": t_stop}
    completed = termination == "completed"

    w = t >= t_s
    itae = 0.0
    ok = True
    for c in _CHANNELS:
        e = _f(ds, f"e_{c}")
        if e is None:
            continue
        if objective == "legacy-alpha" and c != ch:
            continue
        m = w & np.isfinite(e)
        ok &= bool(np.all(np.isfinite(e[w])))
        itae += trapezoid((t[m] - t_s) * np.abs(e[m]) / scale, t[m])
    terms["itae"] = itae
    e_step = _f(ds, f"e_{ch}") if ch is not None else None
    if e_step is not None:
        m = np.isfinite(e_step)
        em = error_step_metrics(t[m], e_step[m], t_step=t_s, amplitude=amp)
        terms["err_overshoot_pct"] = em["err_overshoot_pct"]
        terms["err_settling_time"] = em["err_settling_time"]
        after = m & (t >= t_s)
        peak = float(np.max(np.abs(e_step[after]))) if np.any(after) else math.nan
        terms["err_peak_abs_pct"] = 100.0 * peak / scale
    limit = math.radians(float(info.get("actuator_limit_deg") or 20.0))
    rate_limit = float(info.get("actuator_rate_limit") or 10.0)
    at_limit = np.zeros(t.shape, dtype=bool)
    activity = 0.0
    tv = 0.0
    for s in _SURFACES:
        d = _f(ds, s)
        if d is None:
            continue
        fin = np.isfinite(d)
        at_limit |= fin & (np.abs(d) >= AMPLITUDE_LIMIT_FRACTION * limit)
        dd = np.diff(np.where(fin, d, 0.0))
        dt = np.diff(t)
        with np.errstate(divide="ignore", invalid="ignore"):
            rate = np.where(dt > 0.0, dd / dt, 0.0)
        at_limit[:-1] |= np.abs(rate) >= RATE_LIMIT_FRACTION * rate_limit
        activity += float(np.sum((rate / _RATE_SCALE) ** 2 * dt))
        tv += float(np.sum(np.abs(dd)))
    terms["sat_time_s"] = zoh_duration(at_limit, t)
    terms["activity"] = activity
    terms["total_variation_deg"] = math.degrees(tv)

    if objective == "itae":
        value = itae
    elif objective == "step-error":
        os_frac = (terms.get("err_overshoot_pct") or 0.0) / 100.0
        value = itae + W_OS * os_frac + W_SAT * terms["sat_time_s"] + W_ACT * activity
    else:  # legacy-alpha: alpha overshoot against the final command value
        y = _f(ds, ch) if ch is not None else None
        os_frac = 0.0
        if y is not None and ch is not None:
            cmd = _f(ds, f"{ch}_cmd")
            assert cmd is not None
            y0 = float(cmd[-1]) - amp
            z = (y[w] - y0) / amp
            os_frac = max(0.0, float(np.nanmax(z)) - 1.0)
        value = itae + 20.0 * os_frac**2 + W_SAT * terms["sat_time_s"] + W_ACT * activity
    if not completed or not ok or not math.isfinite(value):
        frac = t_stop / duration if math.isfinite(t_stop) and duration > 0 else 0.0
        value = FAIL_BASE * (2.0 - min(max(frac, 0.0), 1.0))
        completed = False
    terms = {
        k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in terms.items()
    }
    return RunScore(value=float(value), completed=completed, terms=terms)

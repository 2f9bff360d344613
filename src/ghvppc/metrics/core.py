"""Performance metrics of one run, computed from its *saved* time series.

The input is the :class:`xarray.Dataset` written by
:meth:`ghvppc.results.result.SimulationResult.to_xarray` (or the result itself, or a
Dataset re-opened from its netCDF file).  Every definition is in ``docs/metrics.md``.
The output is a flat ``dict`` of plain Python ``float``/``int``/``str``/``None`` values
(JSON-serialisable with ``json.dumps(..., allow_nan=False)``): ``None`` marks a metric
that is undefined for this run (e.g. a settling time of a response that never settles).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ghvppc.metrics.step import (
    count_intervals,
    error_step_metrics,
    step_metrics,
    trapezoid,
    zoh_duration,
)

if TYPE_CHECKING:  # pragma: no cover
    import xarray as xr

__all__ = [
    "AMPLITUDE_LIMIT_FRACTION",
    "CHANNELS",
    "DEFAULT_AMPLITUDE_LIMIT",
    "DEFAULT_RATE_LIMIT",
    "RATE_LIMIT_FRACTION",
    "SS_FRACTION",
    "SURFACES",
    "TRACK_BAND",
    "TRACK_MAX_OUTSIDE_FRACTION",
    "StepSpec",
    "as_dataset",
    "compute_metrics",
    "display_unit",
    "metric_unit",
    "tracking_criterion",
]

FloatArray = NDArray[np.float64]
MetricValue = float | int | str | None

#: attitude channels (variables ``X``, ``X_cmd``, ``e_X``)
CHANNELS: tuple[str, ...] = ("alpha", "beta", "mu")
#: control surfaces (actual deflections ``delta_*``)
SURFACES: tuple[str, ...] = ("delta_e", "delta_a", "delta_r")
#: paper §4: +-20 deg amplitude limit (rad) and 10 rad/s rate limit
DEFAULT_AMPLITUDE_LIMIT = math.radians(20.0)
DEFAULT_RATE_LIMIT = 10.0
#: a surface is "at the amplitude limit" when |delta| >= 0.999 * limit
AMPLITUDE_LIMIT_FRACTION = 0.999
#: an interval is "at the rate limit" when |delta_{i+1} - delta_i| / dt_i >= 0.999 * rate limit
RATE_LIMIT_FRACTION = 0.999
#: steady-state error: time average over the last 10 % of the evaluated span
SS_FRACTION = 0.1
#: "tracked": |e_X| within this band (rad, 0.5 deg) over the final 10 % of the run ...
TRACK_BAND = math.radians(0.5)
#: ... and outside it for at most this fraction of the evaluated span (docs/metrics.md)
TRACK_MAX_OUTSIDE_FRACTION = 0.1


#: SI unit of each metric, by the part of its key after the channel (``alpha.iae`` -> iae)
METRIC_UNITS: dict[str, str] = {
    "iae": "rad s", "ise": "rad^2 s", "itae": "rad s^2", "rms": "rad", "max_abs": "rad",
    "ss_error": "rad", "final_max_abs": "rad", "time_off_band": "s",
    "overshoot_pct": "%", "peak_time": "s", "rise_time": "s", "settling_time": "s",
    "err_overshoot_pct": "%", "err_settling_time": "s", "err_itae": "s^2",
    "time_outside": "s", "n_outside": "count", "pcr_resets": "count",
    "effort": "rad^2 s", "total_variation": "rad", "frac_amp_limit": "fraction",
    "frac_rate_limit": "fraction", "cmd_max_abs": "rad",
    "eps_max_abs": "1", "eps_tail_mean_abs": "1", "eps_max_abs_after_step": "1",
    "termination_time": "s", "t_start": "s", "t_end": "s", "n_samples": "count",
    "n_nonfinite": "count", "tracked": "1 = yes", "amplitude": "rad", "rate": "rad/s",
    "time": "s", "time_mach_out": "s", "time_alpha_out": "s", "time_any_out": "s",
    "altitude_drop_m": "m", "lateral_m": "m", "downrange_m": "m",
}  # fmt: skip


def metric_unit(key: str) -> str | None:
    """SI unit of a metric key or table column (``"alpha.iae"`` -> ``"rad s"``); None if none.

    ``limits.amplitude`` is rad, ``limits.rate`` rad/s, ``step.time`` s, ``step.amplitude``
    rad; keys with a prefix (``post_shock.alpha.iae``) take the unit of their last part.
    """
    tail = key.rsplit(".", 1)[-1]
    return METRIC_UNITS.get(tail)


def display_unit(key: str) -> tuple[float, str | None]:
    """Scale and unit for showing a metric to people: angles in degrees, the rest SI.

    ``rad`` -> deg, ``rad s`` -> deg s, ``rad^2 s`` -> deg^2 s, ``rad/s`` -> deg/s.
    """
    unit = metric_unit(key)
    if unit is None or "rad" not in unit:
        return 1.0, unit
    power = 2 if "rad^2" in unit else 1
    return math.degrees(1.0) ** power, unit.replace("rad^2", "deg^2").replace("rad", "deg")


def tracking_criterion() -> str:
    """The tracking tolerance in words (stored with every run, printed by the CLI)."""
    return (
        f"tracked = completed and, on every channel alpha, beta, mu, "
        f"|e| <= {math.degrees(TRACK_BAND):g} deg over the last {100 * SS_FRACTION:g} % "
        f"of the run and |e| > {math.degrees(TRACK_BAND):g} deg for at most "
        f"{100 * TRACK_MAX_OUTSIDE_FRACTION:g} % of it (e = angle - prefiltered command)"
    )


@dataclass(frozen=True)
class StepSpec:
    """Description of a step test.

    Attributes
    ----------
    channel : str
        ``"alpha"``, ``"beta"`` or ``"mu"``.
    time : float
        Time of the (raw) step, s.
    amplitude : float
        Signed step amplitude, rad (paper Fig. 6: ``math.radians(5.0)`` at 2 s).
    """

    channel: str
    time: float
    amplitude: float

    def __post_init__(self) -> None:
        if self.channel not in CHANNELS:
            raise ValueError(f"step channel must be one of {CHANNELS}, got {self.channel!r}")
        if not math.isfinite(self.time):
            raise ValueError(f"step time must be finite, got {self.time}")
        if not math.isfinite(self.amplitude):
            raise ValueError(f"step amplitude must be finite, got {self.amplitude}")

    @classmethod
    def coerce(cls, step: StepSpec | Mapping[str, Any] | Sequence[Any]) -> StepSpec:
        """Build a :class:`StepSpec` from itself, a mapping or a ``(channel, time, amp)`` tuple.

        Mapping keys: ``channel``, ``time`` (or ``t_step``), ``amplitude`` (rad).
        """
        if isinstance(step, StepSpec):
            return step
        if isinstance(step, Mapping):
            t = step["time"] if "time" in step else step["t_step"]
            return cls(str(step["channel"]), float(t), float(step["amplitude"]))
        ch, t, amp = step
        return cls(str(ch), float(t), float(amp))


def as_dataset(obj: Any) -> xr.Dataset:
    """Return ``obj`` as a Dataset: a :class:`SimulationResult` is converted with ``to_xarray``."""
    if hasattr(obj, "to_xarray") and not hasattr(obj, "data_vars"):
        return obj.to_xarray()
    return obj


def _get(ds: Any, name: str) -> FloatArray | None:
    if name not in ds.variables:
        return None
    return np.asarray(ds[name].values, dtype=np.float64)


def _num(x: float | None) -> float | None:
    """Plain float, ``None`` for undefined or non-finite values."""
    if x is None:
        return None
    v = float(x)
    return v if math.isfinite(v) else None


def _attr_float(attrs: Mapping[str, Any], keys: Sequence[str], default: float) -> float:
    for k in keys:
        if k in attrs:
            try:
                v = float(attrs[k])
            except (TypeError, ValueError):
                continue
            if math.isfinite(v) and v > 0.0:
                return v
    return default


def _channel_error(ds: Any, ch: str) -> FloatArray | None:
    e = _get(ds, f"e_{ch}")
    if e is not None:
        return e
    y, c = _get(ds, ch), _get(ds, f"{ch}_cmd")
    if y is None or c is None:
        return None
    return y - c


_ERROR_KEYS = ("iae", "ise", "itae", "rms", "max_abs", "ss_error", "final_max_abs", "time_off_band")


def _error_metrics(t: FloatArray, e: FloatArray, t_ref: float) -> dict[str, MetricValue]:
    """IAE, ISE, ITAE, RMS, max |e|, steady-state error, tracking-band numbers."""
    if e.size == 0:
        return dict.fromkeys(_ERROR_KEYS)
    ae = np.abs(e)
    ise = trapezoid(e * e, t)
    span = float(t[-1] - t[0])
    rms = math.sqrt(ise / span) if span > 0.0 else float(ae[0])
    tail = t >= t[-1] - SS_FRACTION * span
    t_tail, e_tail = t[tail], e[tail]
    tail_span = float(t_tail[-1] - t_tail[0])
    ss = trapezoid(e_tail, t_tail) / tail_span if tail_span > 0.0 else float(e_tail[-1])
    return {
        "iae": _num(trapezoid(ae, t)),
        "ise": _num(ise),
        "itae": _num(trapezoid(np.maximum(t - t_ref, 0.0) * ae, t)),
        "rms": _num(rms),
        "max_abs": _num(float(np.max(ae))),
        "ss_error": _num(ss),
        "final_max_abs": _num(float(np.max(np.abs(e_tail)))),
        "time_off_band": _num(zoh_duration(ae > TRACK_BAND, t)),
    }


def _tracked(out: Mapping[str, MetricValue], completed: bool) -> tuple[bool, str]:
    """The tracked status and, when not tracked, why (first failing condition)."""
    if not completed:
        return False, "run did not complete"
    t0, t1 = out.get("t_start"), out.get("t_end")
    total = float(t1) - float(t0) if t0 is not None and t1 is not None else 0.0
    band = math.degrees(TRACK_BAND)
    for ch in CHANNELS:
        fin, off = out.get(f"{ch}.final_max_abs"), out.get(f"{ch}.time_off_band")
        if fin is None and off is None:
            continue
        if fin is None or off is None:
            return False, f"{ch} error not finite"
        if float(fin) > TRACK_BAND:
            return False, f"final |e_{ch}| {math.degrees(float(fin)):.3g} deg"
        if float(off) > TRACK_MAX_OUTSIDE_FRACTION * total:
            return False, f"|e_{ch}| > {band:g} deg for {float(off):.3g} s"
    return True, ""


def _bounds_on(src: Any, ch: str, t: FloatArray) -> tuple[FloatArray, FloatArray] | None:
    """``rho_lower``/``rho_upper`` of ``src`` on the times ``t`` (NaN outside its span)."""
    lo, up = _get(src, f"rho_lower_{ch}"), _get(src, f"rho_upper_{ch}")
    if lo is None or up is None:
        return None
    ts = np.asarray(src["time"].values, dtype=np.float64)
    if ts.shape == t.shape and np.array_equal(ts, t):
        return lo, up
    ok = np.isfinite(lo) & np.isfinite(up) & np.isfinite(ts)
    if np.count_nonzero(ok) < 1:
        return np.full_like(t, np.nan), np.full_like(t, np.nan)
    tk = ts[ok]
    inside = (t >= tk[0]) & (t <= tk[-1])
    lo_i = np.where(inside, np.interp(t, tk, lo[ok]), np.nan)
    up_i = np.where(inside, np.interp(t, tk, up[ok]), np.nan)
    return lo_i, up_i


def _surface_metrics(
    t: FloatArray, d: FloatArray, limit: float, rate_limit: float
) -> dict[str, MetricValue]:
    keys = ("effort", "total_variation", "max_abs", "frac_amp_limit", "frac_rate_limit")
    if d.size == 0:
        return dict.fromkeys(keys)
    dt = np.diff(t)
    span = float(np.sum(dt))
    at_amp = np.abs(d) >= AMPLITUDE_LIMIT_FRACTION * limit
    out: dict[str, MetricValue] = {
        "effort": _num(trapezoid(d * d, t)),
        "total_variation": _num(float(np.sum(np.abs(np.diff(d))))),
        "max_abs": _num(float(np.max(np.abs(d)))),
        "frac_amp_limit": None,
        "frac_rate_limit": None,
    }
    if span > 0.0:
        out["frac_amp_limit"] = _num(zoh_duration(at_amp, t) / span)
        with np.errstate(divide="ignore", invalid="ignore"):
            rate = np.abs(np.diff(d)) / dt
        at_rate = np.where(dt > 0.0, rate >= RATE_LIMIT_FRACTION * rate_limit, False)
        out["frac_rate_limit"] = _num(float(np.sum(dt[at_rate])) / span)
    return out


def compute_metrics(
    ds: Any,
    *,
    step: StepSpec | Mapping[str, Any] | Sequence[Any] | None = None,
    t_window: tuple[float | None, float | None] | None = None,
    bounds: Any = None,
    amplitude_limit: float | None = None,
    rate_limit: float | None = None,
) -> dict[str, MetricValue]:
    """Metrics of one run from its saved series (definitions: ``docs/metrics.md``).

    Parameters
    ----------
    ds : xarray.Dataset or SimulationResult
        The run, as written by :meth:`SimulationResult.to_xarray` (SI units, rad).
    step : StepSpec, mapping or tuple, optional
        Step test ``(channel, time [s], amplitude [rad])``; adds the step-response
        metrics of that channel and makes ITAE weights start at the step time.
    t_window : (t_start, t_end), optional
        Evaluate only samples with ``t_start <= t <= t_end`` (``None`` = open end).
    bounds : xarray.Dataset or SimulationResult, optional
        Take ``rho_lower_X``/``rho_upper_X`` from this run instead of ``ds`` (e.g. the
        NPPC bounds applied to a PID run, as in Figs 13-15); linearly interpolated on
        the times of ``ds``.  PCR reset counts always come from ``ds``.
    amplitude_limit, rate_limit : float, optional
        Actuator limits, rad and rad/s.  Default: the attributes ``actuator_limit``
        (rad) / ``actuator_limit_deg`` and ``actuator_rate_limit`` of ``ds`` if present,
        else the paper's 20 deg and 10 rad/s.

    Returns
    -------
    dict
        Flat ``{key: float | int | str | None}``; ``None`` = undefined.  Keys:

        * run: ``termination``, ``termination_time``, ``t_start``, ``t_end``,
          ``n_samples``, ``n_nonfinite`` (samples of the window excluded because an
          attitude error is non-finite), ``limits.amplitude``, ``limits.rate``,
          ``tracked`` (1 when the run completed and every channel's error stayed in
          the tracking band, :func:`tracking_criterion`; else 0) and
          ``tracked_reason`` (why not, or "");
          with a step also ``step.channel``, ``step.time``, ``step.amplitude``;
        * per channel ``X`` in alpha, beta, mu: ``X.iae``, ``X.ise``, ``X.itae``,
          ``X.rms``, ``X.max_abs``, ``X.ss_error``, ``X.final_max_abs`` (max |e| over
          the last 10 %), ``X.time_off_band`` (time with |e| > :data:`TRACK_BAND`);
        * step channel: ``X.overshoot_pct``, ``X.peak_time``, ``X.rise_time``,
          ``X.settling_time`` (the angle against the final command value, Fig. 6) and
          ``X.err_overshoot_pct``, ``X.err_settling_time``, ``X.err_itae`` (the control
          error against the prefiltered command, Fig. 7);
        * when bounds exist (PPC runs or ``bounds=``): ``X.time_outside``,
          ``X.n_outside``; PPC runs: ``X.pcr_resets``;
        * per surface ``S`` in delta_e, delta_a, delta_r: ``S.effort``,
          ``S.total_variation``, ``S.max_abs``, ``S.frac_amp_limit``,
          ``S.frac_rate_limit``;
        * aero validity: ``aero.time_mach_out``, ``aero.time_alpha_out``,
          ``aero.time_any_out`` (s).
    """
    ds = as_dataset(ds)
    bsrc = as_dataset(bounds) if bounds is not None else ds
    spec = StepSpec.coerce(step) if step is not None else None
    attrs: Mapping[str, Any] = ds.attrs
    limit = (
        float(amplitude_limit)
        if amplitude_limit is not None
        else _attr_float(attrs, ("actuator_limit",), math.nan)
    )
    if not math.isfinite(limit):
        limit = math.radians(
            _attr_float(attrs, ("actuator_limit_deg",), math.degrees(DEFAULT_AMPLITUDE_LIMIT))
        )
    rlim = (
        float(rate_limit)
        if rate_limit is not None
        else _attr_float(attrs, ("actuator_rate_limit",), DEFAULT_RATE_LIMIT)
    )

    t_all = np.asarray(ds["time"].values, dtype=np.float64)
    win = np.isfinite(t_all)
    if t_window is not None:
        lo_t, hi_t = t_window
        if lo_t is not None:
            win &= t_all >= lo_t
        if hi_t is not None:
            win &= t_all <= hi_t
    t_run0 = float(t_all[np.isfinite(t_all)][0]) if np.any(np.isfinite(t_all)) else 0.0
    t_ref = spec.time if spec is not None else t_run0

    out: dict[str, MetricValue] = {
        "termination": str(attrs.get("termination_reason", "unknown")),
        "termination_time": _num(attrs.get("termination_time")),
        "limits.amplitude": limit,
        "limits.rate": rlim,
    }
    if spec is not None:
        out.update(
            {"step.channel": spec.channel, "step.time": spec.time, "step.amplitude": spec.amplitude}
        )

    errors = {ch: _channel_error(ds, ch) for ch in CHANNELS}
    finite_all = win.copy()
    for e in errors.values():
        if e is not None:
            finite_all &= np.isfinite(e)
    tw = t_all[win]
    out["t_start"] = _num(float(tw[0])) if tw.size else None
    out["t_end"] = _num(float(tw[-1])) if tw.size else None
    out["n_samples"] = int(np.count_nonzero(win))
    out["n_nonfinite"] = int(np.count_nonzero(win & ~finite_all))

    for ch in CHANNELS:
        e = errors[ch]
        if e is None:
            continue
        m = win & np.isfinite(e)
        for k, v in _error_metrics(t_all[m], e[m], t_ref).items():
            out[f"{ch}.{k}"] = v
        if spec is not None and spec.channel == ch:
            y, c = _get(ds, ch), _get(ds, f"{ch}_cmd")
            if y is not None and c is not None:
                ms = win & np.isfinite(y) & np.isfinite(c)
                sm = step_metrics(
                    t_all[ms], y[ms], c[ms], t_step=spec.time, amplitude=spec.amplitude
                )
                for k, v in sm.items():
                    out[f"{ch}.{k}"] = _num(v)
            em = error_step_metrics(t_all[m], e[m], t_step=spec.time, amplitude=spec.amplitude)
            for k, v in em.items():
                out[f"{ch}.{k}"] = _num(v)
        rho = _bounds_on(bsrc, ch, t_all)
        if rho is not None:
            lo, up = rho
            mb = m & np.isfinite(lo) & np.isfinite(up)
            outside = (e[mb] <= lo[mb]) | (e[mb] >= up[mb])
            out[f"{ch}.time_outside"] = zoh_duration(outside, t_all[mb])
            out[f"{ch}.n_outside"] = count_intervals(outside)
        reset = _get(ds, f"pcr_reset_{ch}")
        if reset is not None:
            mr = win & np.isfinite(reset)
            out[f"{ch}.pcr_resets"] = int(np.count_nonzero(reset[mr] > 0.5))

    ok, why = _tracked(out, out["termination"] == "completed")
    out["tracked"], out["tracked_reason"] = int(ok), why

    for s in SURFACES:
        d = _get(ds, s)
        if d is None:
            continue
        md = win & np.isfinite(d)
        for k, v in _surface_metrics(t_all[md], d[md], limit, rlim).items():
            out[f"{s}.{k}"] = v

    flags = _get(ds, "aero_validity_flags")
    if flags is not None:
        mf = win & np.isfinite(flags)
        fl = flags[mf].astype(np.int64)
        tf = t_all[mf]
        out["aero.time_mach_out"] = zoh_duration((fl & 1) != 0, tf)
        out["aero.time_alpha_out"] = zoh_duration((fl & 2) != 0, tf)
        out["aero.time_any_out"] = zoh_duration(fl != 0, tf)
    return out

"""The result of one simulation: arrays in SI, export to xarray/netCDF."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ghvppc.control.diagnostics import DIAG_GROUPS, DIAGNOSTICS, N_DIAG
from ghvppc.vehicle.layout import S_ALPHA, S_BETA, S_H, S_MU, STATE, STATE_NAMES

if TYPE_CHECKING:  # pragma: no cover
    import xarray as xr

    from ghvppc.results.series import RunSeries

_CMD = ("alpha", "beta", "mu")
#: decimals kept in a step time (the float error of ``t0 + k*dt`` is ~1e-14 s at 100 s)
STEP_TIME_DECIMALS = 12


def step_time(t0: float, dt: float, k: int) -> float:
    """Time of step ``k``, ``t0 + k dt`` rounded to the step (16.51, not 16.509999999999998)."""
    return round(float(t0) + int(k) * float(dt), STEP_TIME_DECIMALS)


_SURF = ("delta_e", "delta_a", "delta_r")


class Deferred:
    """A series given as ``fn(*args)``, evaluated when a result's field is first read.

    A :class:`SimulationResult` field that allows it (``qbar``) may be constructed with
    one; the first read evaluates it once and the result keeps the array (reads after
    that are plain attribute reads).  A pickled or copied result holds the array.
    """

    __slots__ = ("args", "fn")

    def __init__(self, fn: Callable[..., NDArray[np.float64]], *args: Any) -> None:
        self.fn = fn
        self.args = args

    def __call__(self) -> NDArray[np.float64]:
        return self.fn(*self.args)

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        return np.asarray, (self(),)


class _DeferredSeries:
    """Data descriptor of a result field that may be given as a :class:`Deferred`.

    The value lives in the instance's ``__dict__`` under the field's name; a
    :class:`Deferred` is replaced by its array on the first read.  The dataclass sees
    no default (the class-level read raises ``AttributeError``).
    """

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: Any, owner: type | None = None) -> NDArray[np.float64]:
        if obj is None:
            raise AttributeError(self.name)
        value = obj.__dict__[self.name]
        if isinstance(value, Deferred):
            value = value()
            obj.__dict__[self.name] = value
        return value  # type: ignore[no-any-return]

    def __set__(self, obj: Any, value: NDArray[np.float64] | Deferred) -> None:
        obj.__dict__[self.name] = value


@dataclass(frozen=True)
class SimulationResult:
    """Time series of one run, everything in SI.

    Attributes
    ----------
    t : ndarray (n,)
        Sample times, s.
    x : ndarray (n, 18)
        States (layout :mod:`ghvppc.vehicle.layout`); deflections are the actual
        ones acting over the step that starts at ``t``.
    cmd, cmd_dot : ndarray (n, 3)
        Prefiltered commands alpha, beta, mu (rad) and their derivatives.
    u : ndarray (n, 3)
        Deflection commands from the controller (rad).
    diag : ndarray (n, N_DIAG)
        Controller diagnostics, one column per entry of
        :mod:`ghvppc.control.diagnostics` (``N_DIAG`` in all).
    flags : ndarray (n,)
        Aero-validity bits (1 Mach outside the fit, 2 alpha outside the fit).
    mach, qbar : ndarray (n,)
        Recomputed from the state (nominal atmosphere).  ``qbar`` may be given as a
        :class:`Deferred` (what the loop's results do: its ``pow`` per sample is paid
        when the series is first read, by :meth:`series`, :meth:`to_xarray` or
        :meth:`save`).
    termination : str
        ``completed`` or the failure reason.
    termination_time : float
        Time of termination, s: ``t0 + termination_step * dt`` rounded to the step
        (:func:`step_time`).
    attrs : dict
        Metadata: scenario, controller, parameters (JSON), seed, version, ...
    termination_step : int
        Index of the integrator step at termination (``-1``: not recorded).
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    cmd: NDArray[np.float64]
    cmd_dot: NDArray[np.float64]
    u: NDArray[np.float64]
    diag: NDArray[np.float64]
    flags: NDArray[np.int64]
    mach: NDArray[np.float64]
    if TYPE_CHECKING:  # read as an array; the constructor also takes a Deferred
        qbar: NDArray[np.float64]
    else:
        qbar: _DeferredSeries = _DeferredSeries()
    termination: str
    termination_time: float
    dt: float
    is_ppc: bool = False
    attrs: dict[str, Any] = field(default_factory=dict)
    termination_step: int = -1

    def stored(self, name: str) -> Any:
        """Field ``name`` as stored: a :class:`Deferred` series is not evaluated."""
        return self.__dict__[name]

    @property
    def completed(self) -> bool:
        """True when the run reached its final time without a numerical failure."""
        return self.termination == "completed"

    def state(self, name: str) -> NDArray[np.float64]:
        """One state's time series by name (e.g. ``"alpha"``)."""
        return self.x[:, STATE_NAMES.index(name)]

    @property
    def error(self) -> NDArray[np.float64]:
        """Tracking errors ``actual - command`` of alpha, beta, mu, shape (n, 3)."""
        return self.x[:, [S_ALPHA, S_BETA, S_MU]] - self.cmd

    def to_xarray(self) -> xr.Dataset:
        """Self-describing :class:`xarray.Dataset` (SI, ``units``/``long_name`` attributes).

        The Dataset of :meth:`series` (``SimulationResult.series``: without what a
        subclass adds there).
        """
        return SimulationResult.series(self).to_xarray()  # type: ignore[no-any-return]

    def series(self) -> RunSeries:
        """The variables and attributes of :meth:`to_xarray`, as arrays, without xarray.

        Same names, order, values (the same arrays), dtypes and attributes
        (:class:`ghvppc.results.series.RunSeries`).
        """
        from ghvppc.results.series import RunSeries, Series

        data: dict[str, Any] = {}
        for k, name, unit, long_name in STATE.columns():
            data[name] = ("time", self.x[:, k], {"units": unit, "long_name": long_name})
        err = self.error
        for k, ch in enumerate(_CMD):
            data[f"{ch}_cmd"] = (
                "time",
                self.cmd[:, k],
                {"units": "rad", "long_name": f"prefiltered {ch} command"},
            )
            data[f"{ch}_cmd_dot"] = (
                "time",
                self.cmd_dot[:, k],
                {"units": "rad/s", "long_name": f"derivative of the prefiltered {ch} command"},
            )
            data[f"e_{ch}"] = (
                "time",
                err[:, k],
                {"units": "rad", "long_name": f"{ch} tracking error (actual - command)"},
            )
        for k, s in enumerate(_SURF):
            data[f"{s}_cmd"] = (
                "time",
                self.u[:, k],
                {"units": "rad", "long_name": f"{s} command from the controller"},
            )
        data["mach"] = ("time", self.mach, {"units": "1", "long_name": "Mach number"})
        data["qbar"] = (
            "time",
            self.qbar,
            {"units": "Pa", "long_name": "dynamic pressure (nominal atmosphere)"},
        )
        data["aero_validity_flags"] = (
            "time",
            self.flags.astype(np.int8),
            {
                "units": "1",
                "long_name": (
                    "aero database range: bit 1 Mach outside 4-24,"
                    " bit 2 alpha outside 0-12 deg (polynomial argument)"
                ),
            },
        )
        # the diagnostics layout names the series; "e" comes from the state, the
        # PPC-only entries are written for PPC controllers only
        for k, name, unit, long_name in DIAGNOSTICS.columns(tags=("ppc",) if self.is_ppc else ()):
            data[name] = ("time", self.diag[:, k], {"units": unit, "long_name": long_name})
        attrs = {
            k: (json.dumps(v) if isinstance(v, (dict, list, tuple)) else v)
            for k, v in self.attrs.items()
        }
        attrs.update(
            termination_reason=self.termination,
            termination_time=self.termination_time,
            termination_step=int(self.termination_step),
            dt=self.dt,
            Conventions="CF-1.8",
        )
        attrs = {k: ("" if v is None else v) for k, v in attrs.items()}
        return RunSeries(
            {name: Series(values, va) for name, (_dim, values, va) in data.items()},
            Series(self.t, {"units": "s", "long_name": "time"}),
            attrs,
        )

    def save(
        self,
        path: str | Path,
        *,
        compress: bool = True,
        decimate: int = 1,
        float32: bool = False,
    ) -> Path:
        """Write the netCDF-4 file atomically (zlib + shuffle, lossless, by default).

        ``decimate`` keeps every n-th sample (and the last); ``float32`` narrows the
        series (lossy).  See :class:`ghvppc.results.netcdf.NetcdfOptions`.
        """
        from ghvppc.results.netcdf import NetcdfOptions, write_netcdf

        opts = NetcdfOptions(compress=compress, decimate=decimate, float32=float32)
        return write_netcdf(self.to_xarray(), path, opts)

    @classmethod
    def from_netcdf(cls, path: str | Path) -> SimulationResult:
        """Read a saved run back as a :class:`SimulationResult` (data, never code).

        The file is read fully and closed.  ``open_dataset(path)`` of xarray gives
        the same data as a Dataset.  See :meth:`from_xarray` for what is restored.
        """
        import xarray as xr

        with xr.open_dataset(path) as ds:
            return cls.from_xarray(ds.load())

    @classmethod
    def from_xarray(cls, ds: xr.Dataset) -> SimulationResult:
        """Rebuild a result from :meth:`to_xarray` output (or a file written from it).

        Every stored series comes back as float64 (a ``--float32`` file is widened;
        a file written with ``--decimate`` keeps its own sample times).  Series the file does
        not hold are zero: the controller diagnostics a non-PPC run does not write,
        the servo-rate states of files written before they were stored; the
        diagnostic group ``e`` is restored from ``e_alpha/e_beta/e_mu``.  JSON-valued
        attributes (dicts, lists) are decoded.
        """
        t = np.asarray(ds["time"].values, dtype=np.float64)
        n = t.size

        def col(name: str) -> NDArray[np.float64]:
            if name in ds.variables:
                return np.asarray(ds[name].values, dtype=np.float64)
            return np.zeros(n)

        x = np.stack([col(name) for name in STATE_NAMES], axis=1)
        cmd = np.stack([col(f"{ch}_cmd") for ch in _CMD], axis=1)
        cmd_dot = np.stack([col(f"{ch}_cmd_dot") for ch in _CMD], axis=1)
        u = np.stack([col(f"{s}_cmd") for s in _SURF], axis=1)
        diag = np.zeros((n, N_DIAG))
        for group, off, chans, _unit in DIAG_GROUPS:
            for k, ch in enumerate(chans):
                name = f"e_{ch}" if group == "e" else f"{group}_{ch}"
                diag[:, off + k] = col(name)
        flags = np.asarray(
            ds["aero_validity_flags"].values if "aero_validity_flags" in ds.variables
            else np.zeros(n), dtype=np.int64,
        )  # fmt: skip
        reserved = {"termination_reason", "termination_time", "termination_step", "dt",
                    "Conventions", "tracked", "tracked_reason", "tracking_criterion"}  # fmt: skip
        attrs: dict[str, Any] = {}
        for k, v in ds.attrs.items():
            if k in reserved:
                continue
            if isinstance(v, str) and v[:1] in "{[":
                try:
                    v = json.loads(v)
                except ValueError:
                    pass
            attrs[k] = v.item() if isinstance(v, np.generic) else v
        a = ds.attrs
        return cls(
            t=t, x=x, cmd=cmd, cmd_dot=cmd_dot, u=u, diag=diag, flags=flags,
            mach=col("mach"), qbar=col("qbar"),
            termination=str(a.get("termination_reason", "unknown")),
            termination_time=float(a.get("termination_time", t[-1] if n else math.nan)),
            dt=float(a.get("dt", math.nan)),
            is_ppc="rho_lower_alpha" in ds.variables,
            attrs=attrs,
            termination_step=int(a.get("termination_step", -1)),
        )  # fmt: skip

    def summary(self) -> dict[str, float | str]:
        """A few headline numbers (final altitude drop, max |e| per channel in deg)."""
        err = self.error
        finite = np.isfinite(err).all(axis=1)
        out: dict[str, float | str] = {
            "termination": self.termination,
            "t_end": float(self.t[-1]),
            "altitude_drop_m": float(self.x[0, S_H] - self.x[-1, S_H]),
        }
        for k, ch in enumerate(_CMD):
            e = err[finite, k]
            out[f"max_abs_e_{ch}_deg"] = (
                float(np.max(np.abs(e)) * 180.0 / math.pi) if e.size else math.nan
            )
        return out

"""The runs of a reproduction: one job per (scenario, controller, sweep point, variant).

:func:`plan` expands scenarios into :class:`Job` objects and builds every
:class:`~ghvppc.simulate.engine.RunSpec` up front (so bad input fails before
anything runs); :func:`execute` runs one job, writes its ``timeseries.nc`` and
``metrics.json`` under a root folder and returns a small :class:`Outcome`.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ghvppc.scenarios.config import Scenario, sweep_label
from ghvppc.simulate.engine import RunSpec

__all__ = ["Job", "Outcome", "execute", "extra_metrics", "open_dataset", "plan", "save_dataset"]

#: variant label of the nominal-plant trajectory run of a reentry scenario
NOMINAL = "nominal"


@dataclass(frozen=True)
class Job:
    """One run.

    Attributes
    ----------
    scenario : str
        Scenario name.
    controller : str
        Controller name.
    sweep_value : float or None
        Shock amplitude of a sweep point.
    variant : str
        ``""`` (the scenario as given) or ``"nominal"`` (uncertainty removed,
        for the reentry trajectory of Fig. 12b).
    spec : RunSpec
        The run, fully built.
    info : dict
        :func:`ghvppc.simulate.api.scenario_info` of the run.
    order : int
        Position in the plan (results are reported in this order).
    """

    scenario: str
    controller: str
    sweep_value: float | None
    variant: str
    spec: RunSpec
    info: dict[str, Any]
    order: int

    @property
    def reldir(self) -> Path:
        """Output folder relative to the root: ``<scenario>/<controller>[/<sweep>][/<variant>]``."""
        p = Path(self.scenario) / self.controller
        if self.sweep_value is not None:
            p = p / sweep_label(self.sweep_value)
        if self.variant:
            p = p / self.variant
        return p

    @property
    def label(self) -> str:
        """Short human-readable name."""
        return "/".join(self.reldir.parts)

    @property
    def cost(self) -> float:
        """Relative cost (number of steps) for scheduling the longest jobs first."""
        return float(self.spec.n_steps)


@dataclass(frozen=True)
class Outcome:
    """What a finished job reports back (small; the series are on disk)."""

    job_order: int
    label: str
    scenario: str
    controller: str
    sweep_value: float | None
    variant: str
    termination: str
    termination_time: float
    elapsed: float
    metrics: dict[str, Any] = field(default_factory=dict)


def _nominal(scenario: Scenario) -> Scenario:
    from ghvppc.vehicle.params import Uncertainty

    plant = scenario.plant.model_copy(update={"uncertainty": Uncertainty()})
    return scenario.model_copy(
        update={
            "plant": plant,
            "random_uncertainty": scenario.random_uncertainty.model_copy(
                update={"structural_spread": 0.0}
            ),
        }
    )


def plan(
    scenarios: Iterable[Scenario], controllers: Mapping[str, Iterable[str]] | None = None
) -> list[Job]:
    """Expand scenarios into jobs and build every run spec (raises on bad input).

    Parameters
    ----------
    scenarios : iterable of Scenario
        The scenarios, in report order.
    controllers : mapping, optional
        ``{scenario name: controllers}`` to run instead of the scenario's list.

    Returns
    -------
    list of Job
        Per scenario: each controller at each sweep point; for a reentry
        scenario also the first controller on the nominal plant.
    """
    from ghvppc.simulate.api import build_run_spec

    jobs: list[Job] = []
    for sc in scenarios:
        names = list((controllers or {}).get(sc.name, sc.controllers))
        for name in names:
            for value in sc.sweep_values():
                spec = build_run_spec(sc, name, value)
                info = json.loads(spec.attrs["scenario_info"])
                label = str(spec.attrs["controller"])  # a plugin's display name, not its spec
                jobs.append(Job(sc.name, label, value, "", spec, info, len(jobs)))
        if sc.kind == "reentry" and names:
            nom = _nominal(sc)
            spec = build_run_spec(nom, names[0], None)
            spec.attrs["variant"] = NOMINAL
            info = json.loads(spec.attrs["scenario_info"])
            label = str(spec.attrs["controller"])
            jobs.append(Job(sc.name, label, None, NOMINAL, spec, info, len(jobs)))
    return jobs


def _finite_max_abs(a: np.ndarray) -> float | None:
    a = a[np.isfinite(a)]
    return float(np.max(np.abs(a))) if a.size else None


def extra_metrics(ds: Any, info: Mapping[str, Any]) -> dict[str, Any]:
    """Numbers the claims need beyond :func:`ghvppc.metrics.compute_metrics`.

    * ``traj.altitude_drop_m``, ``traj.lateral_m`` (``|y(end) - y(0)|``),
      ``traj.downrange_m``;
    * PPC runs, per channel ``X``: ``X.eps_max_abs`` (whole run),
      ``X.eps_tail_mean_abs`` (mean over the last 10 % of the run),
      ``X.eps_max_abs_after_step`` (from the first step on);
    * per surface ``S``: ``S.cmd_max_abs`` (commanded, rad).
    """
    t = np.asarray(ds["time"].values, dtype=np.float64)
    out: dict[str, Any] = {}
    h = np.asarray(ds["h"].values, dtype=np.float64)
    north = np.asarray(ds["x"].values, dtype=np.float64)
    y = np.asarray(ds["y"].values, dtype=np.float64)
    ok = np.isfinite(h) & np.isfinite(north) & np.isfinite(y)
    if np.any(ok):
        last = np.flatnonzero(ok)[-1]
        out["traj.altitude_drop_m"] = float(h[0] - h[last])
        out["traj.lateral_m"] = float(abs(y[last] - y[0]))
        out["traj.downrange_m"] = float(north[last] - north[0])
    t_tail = t[-1] - 0.1 * (t[-1] - t[0])
    t_step = info.get("step_time")
    for ch in ("alpha", "beta", "mu"):
        name = f"eps_{ch}"
        if name not in ds.variables:
            continue
        eps = np.asarray(ds[name].values, dtype=np.float64)
        out[f"{ch}.eps_max_abs"] = _finite_max_abs(eps)
        tail = eps[(t >= t_tail) & np.isfinite(eps)]
        out[f"{ch}.eps_tail_mean_abs"] = float(np.mean(np.abs(tail))) if tail.size else None
        if t_step is not None:
            out[f"{ch}.eps_max_abs_after_step"] = _finite_max_abs(eps[t >= float(t_step)])
    for s in ("delta_e", "delta_a", "delta_r"):
        name = f"{s}_cmd"
        if name in ds.variables:
            out[f"{s}.cmd_max_abs"] = _finite_max_abs(np.asarray(ds[name].values))
    return out


def _clean(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, np.generic):
        return _clean(v.item())
    return v


def job_metrics(
    ds: Any, info: Mapping[str, Any], base: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """All metrics of one run: the metrics package's, post-shock window, and extras.

    ``base``: ``run_metrics(ds, info)`` when the caller has computed it already
    (:func:`execute` does, for the tracked status it stores in the series' attributes,
    which no metric reads); computed here otherwise.
    """
    from ghvppc.simulate.api import run_metrics

    m = dict(base) if base is not None else run_metrics(ds, info)
    shock = info.get("shock")
    if shock:
        post = run_metrics(ds, info, t_window=(float(shock["t0"]), None))
        m.update({f"post_shock.{k}": v for k, v in post.items() if "." in k})
    m.update(extra_metrics(ds, info))
    return {k: _clean(v) for k, v in m.items()}


def save_dataset(ds: Any, path: Path, options: Any = None) -> Path:
    """Write ``ds`` atomically as netCDF-4/HDF5 (:func:`ghvppc.results.netcdf.write_netcdf`).

    ``options`` is a :class:`ghvppc.results.netcdf.NetcdfOptions` (default:
    compressed, every sample, float64).
    """
    from ghvppc.results.netcdf import write_netcdf

    return write_netcdf(ds, path, options)


def open_dataset(path: Path) -> Any:
    """Load a saved run fully into memory (either netCDF flavour) and close the file."""
    import xarray as xr

    with xr.open_dataset(path) as ds:
        return ds.load()


def execute(job: Job, root: str | Path, output: Any = None) -> Outcome:
    """Run one job; write ``timeseries.nc`` and ``metrics.json`` under ``root/job.reldir``.

    ``output`` (:class:`ghvppc.results.netcdf.NetcdfOptions`) says how the series
    is stored; the metrics are always computed from the full-resolution run.
    """
    from ghvppc.results.io import write_text_atomic
    from ghvppc.simulate.api import run_metrics, run_spec, tracking_attrs

    t0 = time.perf_counter()
    result = run_spec(job.spec)
    folder = Path(root) / job.reldir
    folder.mkdir(parents=True, exist_ok=True)
    # the series of ``result.to_xarray()`` without xarray (a worker never imports it):
    # the same variables and attributes, the tracked status added as ScenarioResult does
    ds = result.series()
    base = run_metrics(ds, job.info)
    ds.attrs.update(tracking_attrs(base))
    metrics = job_metrics(ds, job.info, base)  # the run's metrics computed once
    save_dataset(ds, folder / "timeseries.nc", output)
    doc = {
        "scenario": job.scenario,
        "controller": job.controller,
        "sweep_value": job.sweep_value,
        "variant": job.variant,
        "metrics": metrics,
    }
    write_text_atomic(folder / "metrics.json", json.dumps(doc, indent=1, allow_nan=False) + "\n")
    return Outcome(
        job_order=job.order,
        label=job.label,
        scenario=job.scenario,
        controller=job.controller,
        sweep_value=job.sweep_value,
        variant=job.variant,
        termination=result.termination,
        termination_time=float(result.termination_time),
        elapsed=time.perf_counter() - t0,
        metrics=metrics,
    )

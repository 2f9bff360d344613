"""Campaign summary: success rates with Wilson intervals, metric percentiles, plots.

* Rates (``finished``, ``in_range``, ``in_bounds`` for PPC controllers,
  ``success``) per controller, with the 95 % Wilson score interval
  (:func:`wilson_interval`).
* Percentiles 5/50/95 of every numeric metric per controller, over the runs
  that finished (a diverged run's metrics cover only its truncated span).
* ``summary.md`` (tables), ``summary.json`` (everything), ``percentiles.csv``
  and the plots in ``plots/``: percentile envelopes (5/50/95 %) of the tracking
  errors over time and distributions (box plots and histograms) of headline
  metrics.  matplotlib is imported inside the plotting functions only.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ghvppc.results.io import write_text_atomic

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = [
    "ENVELOPE_VARIABLES",
    "HEADLINE_METRICS",
    "PERCENTILES",
    "Z_95",
    "metric_percentiles",
    "plot_envelopes",
    "plot_metric_distributions",
    "rate_table",
    "summarise",
    "wilson_interval",
    "write_summary",
]

#: two-sided 95 % standard-normal quantile
Z_95 = 1.959963984540054
PERCENTILES: tuple[float, ...] = (5.0, 50.0, 95.0)
FLAGS: tuple[str, ...] = ("finished", "in_range", "in_bounds", "success")
#: metrics shown in summary.md and the distribution plots (when present)
HEADLINE_METRICS: tuple[str, ...] = (
    "alpha.iae", "alpha.max_abs", "beta.max_abs", "mu.max_abs",
    "alpha.rms", "beta.rms", "mu.rms",
    "alpha.time_outside", "delta_e.effort", "aero.time_any_out",
)  # fmt: skip
_NON_METRICS = {"run", "termination_time"}
#: the series the envelope figure draws
ENVELOPE_VARIABLES: tuple[str, ...] = ("e_alpha", "e_beta", "e_mu")


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion.

    ``(c - h, c + h)`` with ``c = (p + z^2/2n) / (1 + z^2/n)`` and
    ``h = z / (1 + z^2/n) * sqrt(p (1 - p) / n + z^2 / 4n^2)``, ``p = k / n``.
    ``n = 0`` gives ``(0, 1)``.

    Examples
    --------
    >>> lo, hi = wilson_interval(8, 10)
    >>> round(lo, 4), round(hi, 4)
    (0.4902, 0.9433)
    """
    if n < 0 or successes < 0 or successes > n:
        raise ValueError(f"need 0 <= successes <= n, got {successes} of {n}")
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2.0 * n)) / denom
    half = z / denom * math.sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def _controllers(table: pd.DataFrame, order: Sequence[str] | None) -> list[str]:
    present = list(dict.fromkeys(table["controller"].tolist()))
    if order:
        return [c for c in order if c in present] + [c for c in present if c not in order]
    return present


def rate_table(table: pd.DataFrame, controllers: Sequence[str] | None = None) -> pd.DataFrame:
    """Per controller and flag: runs, successes, rate and 95 % Wilson interval."""
    import pandas as pd

    rows = []
    for ctrl in _controllers(table, controllers):
        sub = table[table["controller"] == ctrl]
        for flag in FLAGS:
            if flag not in sub:
                continue
            col = sub[flag]
            valid = col.notna().to_numpy()
            n = int(np.count_nonzero(valid))
            if n == 0:
                continue
            k = int(np.count_nonzero(col[valid].astype(bool).to_numpy()))
            lo, hi = wilson_interval(k, n)
            rows.append({"controller": ctrl, "flag": flag, "n": n, "k": k,
                         "rate": k / n, "ci_low": lo, "ci_high": hi})  # fmt: skip
    return pd.DataFrame(rows, columns=["controller", "flag", "n", "k", "rate", "ci_low",
                                       "ci_high"])  # fmt: skip


def metric_columns(table: pd.DataFrame) -> list[str]:
    """Numeric metric columns of a run table (not flags, draws or bookkeeping)."""
    out = []
    for c, dtype in table.dtypes.items():  # one Series of dtypes, no column looked up
        if c in _NON_METRICS or c in FLAGS or c.startswith("draw.") or c.startswith("limits."):
            continue
        if dtype.kind == "f":
            out.append(c)
    return out


def metric_percentiles(
    table: pd.DataFrame,
    controllers: Sequence[str] | None = None,
    percentiles: Sequence[float] = PERCENTILES,
) -> pd.DataFrame:
    """Percentiles of each metric per controller over the finished runs (finite values).

    One row per (controller, metric) with the metric's SI ``unit`` (angles in rad).
    """
    import pandas as pd

    from ghvppc.metrics import metric_unit

    rows = []
    cols = metric_columns(table)
    for ctrl in _controllers(table, controllers):
        sub = table[(table["controller"] == ctrl) & table["finished"].astype(bool)]
        for c in cols:
            v = sub[c].to_numpy(dtype=np.float64)
            v = v[np.isfinite(v)]
            row: dict[str, Any] = {"controller": ctrl, "metric": c,
                                   "unit": metric_unit(c) or "", "n": int(v.size)}  # fmt: skip
            for p in percentiles:
                row[f"p{p:g}"] = float(np.percentile(v, p)) if v.size else math.nan
            rows.append(row)
    return pd.DataFrame(rows)


def termination_counts(table: pd.DataFrame) -> dict[str, dict[str, int]]:
    """``{controller: {termination reason: count}}``."""
    out: dict[str, dict[str, int]] = {}
    for (ctrl, reason), n in table.groupby(["controller", "termination"]).size().items():
        out.setdefault(str(ctrl), {})[str(reason)] = int(n)
    return out


def summarise(table: pd.DataFrame, controllers: Sequence[str] | None = None) -> dict[str, Any]:
    """Rates, percentiles and termination counts as plain data."""
    return _summarise(table, controllers)[0]


def _summarise(table: pd.DataFrame, controllers: Sequence[str] | None
               ) -> tuple[dict[str, Any], pd.DataFrame]:  # fmt: skip
    """:func:`summarise` and the :func:`metric_percentiles` table it holds."""
    rates = rate_table(table, controllers)
    pct = metric_percentiles(table, controllers)
    n_runs = int(table["run"].nunique()) if len(table) else 0
    return {
        "runs": n_runs,
        "controllers": _controllers(table, controllers),
        "rates": json.loads(rates.to_json(orient="records")),
        "percentiles": json.loads(pct.to_json(orient="records")),
        "terminations": termination_counts(table),
    }, pct


def _fmt(v: float) -> str:
    if not math.isfinite(v):
        return "–"
    a = abs(v)
    if a != 0.0 and (a < 1e-3 or a >= 1e5):
        return f"{v:.3e}"
    return f"{v:.4g}"


def _markdown(summ: Mapping[str, Any], manifest: Mapping[str, Any], plots: list[str]) -> str:
    lines = [f"# Campaign summary: {manifest.get('scenario', '')}", ""]
    disp = manifest.get("dispersions", {}) or {}
    lines += [
        f"* runs: {summ['runs']} of {manifest.get('runs')}, seed {manifest.get('seed')}, "
        f"controllers {', '.join(summ['controllers'])}",
        f"* dispersions: {disp.get('name', '')} — {disp.get('description', '')}",
        f"* package version {manifest.get('package_version')}",
        "* flags: finished = no divergence/non-finite value; in_range = inside the aero "
        "database (Mach 4–24, alpha 0–12 deg polynomial argument) throughout; in_bounds = "
        "error strictly inside the PPC bounds throughout (PPC controllers); "
        "success = finished and in_range.  Intervals: 95 % Wilson score.",
        "",
        "## Rates",
        "",
        "| controller | flag | k / n | rate | 95 % CI |",
        "|---|---|---|---|---|",
    ]
    for r in summ["rates"]:
        lines.append(
            f"| {r['controller']} | {r['flag']} | {r['k']} / {r['n']} | {r['rate']:.3f} | "
            f"[{r['ci_low']:.3f}, {r['ci_high']:.3f}] |"
        )
    lines += ["", "## Terminations", "", "| controller | reason | count |", "|---|---|---|"]
    for ctrl, reasons in summ["terminations"].items():
        for reason, n in sorted(reasons.items()):
            lines.append(f"| {ctrl} | {reason} | {n} |")
    pct = [p for p in summ["percentiles"] if p["metric"] in HEADLINE_METRICS]
    if pct:
        lines += [
            "",
            "## Metrics (finished runs; angles in degrees, `percentiles.csv` has SI)",
            "",
            "| metric | unit | controller | n | p5 | p50 | p95 |",
            "|---|---|---|---|---|---|---|",
        ]
        from ghvppc.metrics import display_unit

        order = {m: i for i, m in enumerate(HEADLINE_METRICS)}
        for p in sorted(pct, key=lambda r: (order[r["metric"]], summ["controllers"].index(
                r["controller"]) if r["controller"] in summ["controllers"] else 0)):  # fmt: skip
            k, unit = display_unit(p["metric"])
            lines.append(
                f"| {p['metric']} | {unit or ''} | {p['controller']} | {p['n']} | "
                f"{_fmt(k * _f(p['p5']))} | {_fmt(k * _f(p['p50']))} | {_fmt(k * _f(p['p95']))} |"
            )
        lines += ["", "All metrics: `percentiles.csv`, `summary.json`."]
    if plots:
        lines += ["", "## Plots", ""] + [f"![{Path(p).stem}]({p})" for p in plots]
    return "\n".join(lines) + "\n"


def _f(v: Any) -> float:
    return math.nan if v is None else float(v)


# ----------------------------------------------------------------------------- plots
def envelope_percentiles(data: np.ndarray) -> np.ndarray:
    """``np.nanpercentile(data, PERCENTILES, axis=0)``, the same numbers, faster.

    NumPy's ``nanpercentile`` along an axis evaluates each column separately in
    Python (``apply_along_axis``): ~0.1 s for 1,000 runs x 1,001 times.  A column
    without NaN has the same percentiles through ``np.percentile`` (the same
    partition and linear interpolation, vectorised), so those columns go through
    it and only the others through ``nanpercentile`` (tested equal, NaN and inf
    included).
    """
    a = np.asarray(data, dtype=np.float64)
    q = np.asarray(PERCENTILES)
    if a.ndim != 2 or a.shape[0] == 0:
        return np.asarray(np.nanpercentile(a, q, axis=0))
    clean = ~np.isnan(a).any(axis=0)
    out = np.empty((q.size, a.shape[1]))
    if clean.any():
        out[:, clean] = np.percentile(a[:, clean], q, axis=0)
    if not clean.all():
        out[:, ~clean] = np.nanpercentile(a[:, ~clean], q, axis=0)
    return out


def plot_envelopes(
    ds: Any, path: str | Path, variables: Sequence[str] = ENVELOPE_VARIABLES
) -> Path | None:
    """5/50/95 % envelopes over runs of each variable against time, per controller (deg).

    ``ds``: an xarray Dataset (dims run, controller, time; :func:`~ghvppc.campaign.
    storage.open_series`) or the same series as :class:`~ghvppc.campaign.storage.
    SeriesArrays` (a campaign's series kept in memory).
    """
    import matplotlib as mpl
    from matplotlib.figure import Figure  # pyplot-free: no backend switched, nothing registered

    from ghvppc.campaign.storage import SeriesArrays

    if isinstance(ds, SeriesArrays):
        names, n_runs = list(ds.data), int(ds.runs.size)
        controllers, t = list(ds.controllers), np.asarray(ds.time)

        def values(var: str, j: int) -> np.ndarray:
            return np.asarray(ds.data[var][:, j, :])
    else:  # an xarray Dataset (open_series)
        names, n_runs = [str(v) for v in ds.data_vars], int(ds.sizes["run"])
        controllers, t = [str(c) for c in ds["controller"].values], np.asarray(ds["time"].values)

        def values(var: str, j: int) -> np.ndarray:
            return np.asarray(ds[var].isel(controller=j).values)

    variables = [v for v in variables if v in names]
    if not variables:
        return None
    fig = Figure(figsize=(8, 2.6 * len(variables)))
    axes = fig.subplots(len(variables), 1, sharex=True, squeeze=False)
    colours = mpl.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, var in zip(axes[:, 0], variables, strict=True):
        for j, ctrl in enumerate(controllers):
            data = np.degrees(np.asarray(values(var, j), dtype=np.float64))
            if not np.isfinite(data).any():
                continue
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                p5, p50, p95 = envelope_percentiles(data)
            col = colours[j % len(colours)]
            ax.fill_between(t, p5, p95, color=col, alpha=0.25, linewidth=0)
            ax.plot(t, p50, color=col, linewidth=1.2, label=f"{ctrl} (median, 5–95 %)")
        ax.set_ylabel(f"{var} [deg]")
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(f"Tracking-error envelopes over {n_runs} runs")
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    _save(fig, out)
    return out


def plot_metric_distributions(
    table: pd.DataFrame, path: str | Path, metrics: Sequence[str] | None = None
) -> Path | None:
    """Box plots (top) and histograms (bottom) of headline metrics per controller."""
    from matplotlib.figure import Figure  # pyplot-free: no backend switched, nothing registered

    have = set(metric_columns(table))  # once, not once per candidate metric
    cols = [m for m in (metrics or HEADLINE_METRICS) if m in have][:6]
    if not cols:
        return None
    fin = table[table["finished"].astype(bool)]
    controllers = _controllers(fin, None) if len(fin) else []
    if not controllers:
        return None
    fig = Figure(figsize=(3.2 * len(cols), 6))
    axes = fig.subplots(2, len(cols), squeeze=False)
    from ghvppc.metrics import display_unit

    for k, m in enumerate(cols):
        scale, unit = display_unit(m)  # angles in degrees on the plot
        label = f"{m} [{unit}]" if unit else m
        data = [scale * fin.loc[fin["controller"] == c, m].to_numpy(dtype=np.float64)
                for c in controllers]  # fmt: skip
        data = [d[np.isfinite(d)] for d in data]
        ax = axes[0, k]
        ax.boxplot([d if d.size else np.array([np.nan]) for d in data], whis=(5, 95),
                   showfliers=False)  # fmt: skip
        ax.set_xticks(range(1, len(controllers) + 1), controllers, fontsize=8)
        # y given: matplotlib then skips placing the title clear of top-side ticks (none
        # here; the same pixels), a tight bounding box of the axis per title and draw
        ax.set_title(label, fontsize=9, y=1.0)
        ax.grid(True, alpha=0.3)
        ax = axes[1, k]
        for c, d in zip(controllers, data, strict=True):
            if d.size:
                ax.hist(d, bins=30, histtype="step", label=c)
        ax.set_xlabel(label, fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[1, 0].legend(fontsize=8)
    axes[0, 0].set_ylabel("5/25/50/75/95 %")
    axes[1, 0].set_ylabel("runs")
    # fixed margins in inches (the labels' room; ``tight_layout`` measured every tick
    # label for the same result and took ~40 % of the figure's time, the end phase's
    # longest task: docs/campaign.md)
    width = 3.2 * len(cols)
    fig.subplots_adjust(left=0.85 / width, right=1.0 - 0.12 / width, bottom=0.09, top=0.95,
                        wspace=0.35, hspace=0.3)  # fmt: skip
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    _save(fig, out)
    return out


def warm_plotting() -> None:
    """Render a small figure to memory: matplotlib's imports, font cache and Agg set-up.

    ~0.5-1 s the summary otherwise spends at the end of a campaign, when the
    kernels are done and a core is idle; :func:`ghvppc.campaign.runner.preload`
    runs it in a background thread while the runs simulate.
    """
    import io

    from matplotlib.figure import Figure

    fig = Figure(figsize=(2, 2))
    axes = fig.subplots(2, 1, squeeze=False)
    axes[0, 0].boxplot([np.arange(3.0)], whis=(5, 95), showfliers=False)
    axes[0, 0].set_title("warm", fontsize=9)
    axes[1, 0].hist(np.arange(3.0), bins=3, histtype="step", label="c")
    axes[1, 0].fill_between([0.0, 1.0], [0.0, 1.0], [1.0, 2.0], alpha=0.2)
    axes[1, 0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(io.BytesIO(), dpi=20, format="png")


def _save(fig: Any, out: Path) -> None:
    from ghvppc.plotting.style import write_figure

    write_figure(fig, out, dpi=110)


def render_concurrently(
    jobs: Sequence[tuple[Path, Callable[[Path], Path | None]]],
) -> list[Path | None]:
    """Run plot jobs ``(path, render)``, the first in a forked child, the rest here.

    Rendering is single-threaded Python (matplotlib's Agg) and the campaign's end
    has a core to spare, so the first job runs in a child forked from this process
    (matplotlib already imported, the data shared copy-on-write) while this process
    renders the others.  Each ``render(path)`` writes its file atomically and returns
    it (``None``: nothing to plot).  The child only renders, writes and exits (its
    exit status says which); if it fails, or ``fork`` is unavailable, or there is one
    core, the job runs here.  The child dies with this process
    (``PR_SET_PDEATHSIG``, :func:`ghvppc._procs.set_parent_death_signal`).  Returns
    each job's path or ``None``, in order.
    """
    import os

    from ghvppc.campaign.base import cpu_count

    if len(jobs) < 2 or not hasattr(os, "fork") or cpu_count() < 2:
        return [render(path) for path, render in jobs]
    import matplotlib.figure  # noqa: F401  (imported once, before the fork)

    from ghvppc._procs import set_parent_death_signal

    parent = os.getpid()
    with warnings.catch_warnings():  # Python >= 3.12 warns about fork with threads
        warnings.simplefilter("ignore", DeprecationWarning)
        pid = os.fork()
    if pid == 0:  # pragma: no cover - the child: render, write, report, exit
        code = 1
        try:
            # dies with this process (a killed campaign leaves no renderer behind);
            # checked after arming, in case the parent died in between
            set_parent_death_signal()
            if os.getppid() == parent:
                code = 0 if jobs[0][1](jobs[0][0]) is not None else 3
        finally:
            os._exit(code)
    rest = [render(path) for path, render in jobs[1:]]
    _, status = os.waitpid(pid, 0)
    code = os.waitstatus_to_exitcode(status)
    path0, render0 = jobs[0]
    first = path0 if code == 0 else None if code == 3 else render0(path0)
    return [first, *rest]


# ----------------------------------------------------------------------------- writer
def write_summary(
    root: str | Path,
    table: pd.DataFrame,
    manifest: Mapping[str, Any],
    *,
    plots: bool = True,
    series: Any = None,
) -> dict[str, Any]:
    """Write ``summary.md``, ``summary.json``, ``percentiles.csv`` and the plots.

    ``series``: the campaign's series (a Dataset with dims run, controller, time, or
    :class:`~ghvppc.campaign.storage.SeriesArrays`) holding at least
    :data:`ENVELOPE_VARIABLES`, when the caller has them in memory
    (:meth:`~ghvppc.campaign.storage.CampaignStore.memory_series`); else the
    envelope figure reads the series files (:func:`~ghvppc.campaign.storage.open_series`).
    """
    root = Path(root)
    controllers = list(manifest.get("controllers") or [])
    summ, pct = _summarise(table, controllers)  # the percentiles once, for both files
    write_text_atomic(root / "percentiles.csv", pct.to_csv(index=False))
    made: list[str] = []
    if plots and len(table):
        jobs: list[tuple[Path, Callable[[Path], Path | None]]] = []
        if series is not None or (
            (root / "series").is_dir() and any((root / "series").glob("batch-*.nc"))
        ):

            def envelopes(path: Path) -> Path | None:
                if series is not None:  # in memory: no file opened again
                    return plot_envelopes(series, path)
                from ghvppc.campaign.storage import open_series

                with open_series(root, lazy=False) as ds:
                    return plot_envelopes(ds, path)

            jobs.append((root / "plots" / "error_envelopes.png", envelopes))
        jobs.append((root / "plots" / "metric_distributions.png",
                     lambda path: plot_metric_distributions(table, path)))  # fmt: skip
        made = [str(p.relative_to(root)) for p in render_concurrently(jobs) if p is not None]
    summ["plots"] = made
    write_text_atomic(root / "summary.json", json.dumps(summ, indent=2, allow_nan=True) + "\n")
    write_text_atomic(root / "summary.md", _markdown(summ, manifest, made))
    return summ

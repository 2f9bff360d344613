"""Disturbance tolerance: the largest disturbance amplitude a controller survives.

**Survives** (also in ``docs/campaign.md``): the run with amplitude ``A``

1. terminates ``completed`` -- no divergence (health limits of the scenario), no
   non-finite state or control -- and
2. has every attitude tracking error back inside the band ``|e_X| <= band``
   (default 0.5 deg, all three channels) from ``t_check = t_end of the
   disturbance + recovery`` (default recovery 3 s) to the end of the run.

The search (:func:`bisect_tolerance`) brackets the survival boundary by
doubling (or halving) the magnitude from a start value, then bisects until
``(hi - lo) <= rel_tol * hi``; ``lo`` (survived) is the reported tolerance.  It
assumes survival is monotone in the magnitude; every evaluated point is kept,
and a survived point above a failed one is reported as ``non_monotone``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ghvppc.campaign.dispersions import SHOCK_AMPLITUDE_KEY, DispersionSet

__all__ = [
    "Criterion",
    "Evaluation",
    "SearchResult",
    "Target",
    "bisect_tolerance",
    "find_tolerance",
    "resolve_target",
    "run_tolerance",
    "tolerance_case",
]

AMPLITUDE = "amplitude"


@dataclass(frozen=True)
class Criterion:
    """When a run counts as survived.

    Attributes
    ----------
    band_deg : float
        Error band, deg, for alpha, beta and mu.
    check_from : float
        Start of the check window, s (the window ends with the run).
    """

    band_deg: float = 0.5
    check_from: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.band_deg) and self.band_deg > 0.0):
            raise ValueError(f"band must be > 0 deg, got {self.band_deg}")

    def describe(self) -> str:
        """One line, for the output."""
        return (
            f"survives = run completed (no divergence, no non-finite value) and "
            f"|e_alpha|, |e_beta|, |e_mu| <= {self.band_deg:g} deg for t >= "
            f"{self.check_from:g} s to the end"
        )

    def judge(self, result: Any) -> tuple[bool, float]:
        """``(survived, max |e| over the check window in deg)``."""
        t = np.asarray(result.t)
        err = np.asarray(result.error)
        win = t >= self.check_from - 1e-9
        peak = float(np.degrees(np.max(np.abs(err[win])))) if np.any(win) else math.nan
        if result.termination != "completed" or not np.any(win):
            return False, peak
        return bool(np.isfinite(peak) and peak <= self.band_deg), peak


@dataclass
class Evaluation:
    """One evaluated amplitude."""

    amplitude: float
    survived: bool
    termination: str
    peak_error_deg: float
    metrics: dict[str, Any] = field(default_factory=dict)


@dataclass
class SearchResult:
    """Outcome of a tolerance search for one controller.

    Attributes
    ----------
    controller : str
        Controller name.
    tolerance : float
        Largest magnitude found to survive (``lo``); ``nan`` if none did.
    lo, hi : float
        Final bracket (survived, failed); ``hi`` is ``inf`` if nothing failed.
    status : str
        ``converged``, ``survives_all`` (no failure up to the largest magnitude
        tried), ``fails_all`` (fails down to the smallest), or ``non_monotone``.
    evaluations : list of Evaluation
        Every evaluated amplitude, in evaluation order.
    """

    controller: str
    tolerance: float
    lo: float
    hi: float
    status: str
    evaluations: list[Evaluation] = field(default_factory=list)

    def as_row(self, sign: float = 1.0) -> dict[str, Any]:
        """Plain dict (no evaluations)."""
        return {
            "controller": self.controller,
            "tolerance": sign * self.tolerance if math.isfinite(self.tolerance) else math.nan,
            "lo": self.lo,
            "hi": self.hi,
            "status": self.status,
            "evaluations": len(self.evaluations),
        }


def bisect_tolerance(
    survives: Callable[[float], bool],
    start: float,
    *,
    rel_tol: float = 0.02,
    growth: float = 2.0,
    max_expand: int = 12,
    max_iter: int = 60,
) -> tuple[float, float, str, list[tuple[float, bool]]]:
    """Bracket and bisect the survival boundary of a magnitude ``a > 0``.

    Parameters
    ----------
    survives : callable
        ``survives(a) -> bool``, assumed monotone (true below the boundary).
    start : float
        First magnitude tried (> 0).
    rel_tol : float
        Stop when ``hi - lo <= rel_tol * hi``.
    growth : float
        Bracketing factor (> 1).
    max_expand : int
        Bracketing steps allowed in each direction.
    max_iter : int
        Bisection steps allowed.

    Returns
    -------
    lo, hi, status, history
        ``lo`` survived (``nan`` if none), ``hi`` failed (``inf`` if none), the
        status (see :class:`SearchResult`) and every ``(a, survived)``.
    """
    if not (math.isfinite(start) and start > 0.0):
        raise ValueError(f"start magnitude must be finite and > 0, got {start}")
    if not (0.0 < rel_tol < 1.0):
        raise ValueError(f"rel_tol must be in (0, 1), got {rel_tol}")
    if growth <= 1.0:
        raise ValueError(f"growth must be > 1, got {growth}")
    history: list[tuple[float, bool]] = []

    def f(a: float) -> bool:
        ok = bool(survives(a))
        history.append((a, ok))
        return ok

    lo, hi = math.nan, math.inf
    a = float(start)
    if f(a):
        lo = a
        for _ in range(max_expand):
            a *= growth
            if f(a):
                lo = a
            else:
                hi = a
                break
        else:
            return lo, hi, "survives_all", history
    else:
        hi = a
        for _ in range(max_expand):
            a /= growth
            if f(a):
                lo = a
                break
            hi = a
        else:
            return lo, hi, "fails_all", history
    for _ in range(max_iter):
        if hi - lo <= rel_tol * hi:
            break
        mid = 0.5 * (lo + hi)
        if f(mid):
            lo = mid
        else:
            hi = mid
    failed = [x for x, ok in history if not ok]
    status = "converged"
    if failed and any(ok and x > min(failed) for x, ok in history):
        status = "non_monotone"
    return lo, hi, status, history


# ----------------------------------------------------------------------------- targets
@dataclass(frozen=True)
class Target:
    """The disturbance amplitude a search varies.

    Attributes
    ----------
    name : str
        What the user asked for (``shock``, ``M_y``, ``0``, a dotted key).
    key : str
        Dotted scenario key of the amplitude (``shock.amplitude`` for a sweep).
    start : float
        Signed starting amplitude (the scenario's value, or the largest sweep value).
    t_end : float
        End of the disturbance, s (start of the recovery time).
    unit : str
        ``N m`` (moment) or ``N`` (force).
    """

    name: str
    key: str
    start: float
    t_end: float
    unit: str


def _unit(channel: str) -> str:
    return "N m" if channel.startswith("M_") else "N"


def resolve_target(scenario: Any, name: str) -> Target:
    """Find disturbance ``name`` in a scenario.

    ``shock`` is the swept shock; an integer is an index into
    ``plant.disturbances``; a channel (``M_y``, ``F_L``, ...) is the first
    disturbance (or the shock) on that channel; a dotted key names any number.
    """
    dist = list(scenario.plant.disturbances)
    shock = scenario.shock

    def of_event(i: int) -> Target:
        ev = dist[i]
        t_end = ev.t0 + (ev.duration if ev.kind != "step" else 0.0)
        return Target(name, f"plant.disturbances.{i}.amplitude", float(ev.amplitude), t_end,
                      _unit(ev.channel))  # fmt: skip

    def of_shock() -> Target:
        assert shock is not None
        amp = max(shock.amplitudes, key=abs)
        return Target(name, SHOCK_AMPLITUDE_KEY, float(amp), shock.t0 + shock.duration,
                      _unit(shock.channel))  # fmt: skip

    if name == "shock":
        if shock is None:
            raise ValueError(f"scenario {scenario.name!r} has no shock sweep")
        return of_shock()
    if name.lstrip("-").isdigit():
        i = int(name)
        if not -len(dist) <= i < len(dist):
            raise ValueError(
                f"scenario {scenario.name!r} has {len(dist)} disturbance(s); index {i} is invalid"
            )
        return of_event(i % len(dist))
    channels = [ev.channel for ev in dist]
    if name in channels:
        return of_event(channels.index(name))
    if shock is not None and name == shock.channel:
        return of_shock()
    if "." in name:
        from ghvppc.campaign.dispersions import get_path

        try:
            value = float(get_path(scenario.model_dump(mode="json"), name))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"--disturbance {name!r}: {exc}") from None
        return Target(name, name, value, 0.0, "")
    from ghvppc._validation import closest

    of_sweep = ["shock", shock.channel] if shock else []
    avail = of_sweep + [f"{i} ({ev.channel} {ev.kind})" for i, ev in enumerate(dist)]
    names = of_sweep + channels
    raise ValueError(
        f"scenario {scenario.name!r} has no disturbance {name!r}{closest(name, names)} "
        f"(available: {', '.join(avail) or 'none'}; or give a dotted key)"
    )


def tolerance_case(scenario: Any, target: Target) -> Any:
    """A :class:`~ghvppc.campaign.cases.ScenarioCase` whose one parameter is the amplitude.

    The scenario is kept as it is, including its own seeded random deviation.
    """
    from ghvppc.campaign.cases import ScenarioCase

    param = {"name": AMPLITUDE, "key": target.key, "distribution": "constant", "value": 0.0}
    disp = DispersionSet.model_validate(
        {"name": "tolerance", "keep_scenario_random": True, "parameter": [param]}
    )
    return ScenarioCase(scenario, disp)


def evaluate(
    case: Any, controller: str, amplitude: float, criterion: Criterion, metric: str | None
) -> Evaluation:
    """Run one amplitude and judge it."""
    from ghvppc.simulate.engine import run

    try:
        spec = case.build(controller, {AMPLITUDE: amplitude}, 0)
        result = run(spec)
    except Exception as exc:
        return Evaluation(amplitude, False, f"error: {type(exc).__name__}: {exc}"[:200], math.nan)
    ok, peak = criterion.judge(result)
    metrics: dict[str, Any] = {}
    try:
        m = case.metrics(result, spec)
        keep = {metric} if metric else set()
        metrics = {k: v for k, v in m.items() if k in keep or k.endswith(".max_abs")}
    except Exception:  # metrics are informative only
        metrics = {}
    return Evaluation(amplitude, ok, str(result.termination), peak, metrics)


def find_tolerance(
    case: Any,
    controller: str,
    criterion: Criterion,
    start: float,
    *,
    rel_tol: float = 0.02,
    metric: str | None = None,
    max_expand: int = 12,
) -> SearchResult:
    """Search the tolerance of one controller (the sign of ``start`` is kept)."""
    sign = -1.0 if start < 0 else 1.0
    evals: list[Evaluation] = []

    def survives(a: float) -> bool:
        ev = evaluate(case, controller, sign * a, criterion, metric)
        evals.append(ev)
        return ev.survived

    lo, hi, status, _ = bisect_tolerance(survives, abs(start), rel_tol=rel_tol,
                                         max_expand=max_expand)  # fmt: skip
    return SearchResult(controller, lo, lo, hi, status, evals)


def _search_task(args: tuple[Any, ...]) -> SearchResult:
    return find_tolerance(*args[:4], rel_tol=args[4], metric=args[5], max_expand=args[6])


def run_tolerance(
    case: Any,
    controllers: Sequence[str],
    criterion: Criterion,
    start: float,
    *,
    rel_tol: float = 0.02,
    metric: str | None = None,
    workers: int = 1,
    max_expand: int = 12,
    on_result: Callable[[SearchResult, int, int], None] | None = None,
) -> list[SearchResult]:
    """Search every controller (in parallel processes when ``workers > 1``).

    ``on_result(result, n_done, n_total)`` is called in this process as each
    controller's search ends; the results are returned in ``controllers`` order.
    """
    tasks = [(case, c, criterion, start, rel_tol, metric, max_expand) for c in controllers]
    done: dict[str, SearchResult] = {}

    def finished(res: SearchResult) -> None:
        done[res.controller] = res
        if on_result is not None:
            on_result(res, len(done), len(tasks))

    if workers <= 1 or len(tasks) == 1:
        for t in tasks:
            finished(_search_task(t))
        return [done[c] for c in controllers]
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from ghvppc.campaign.executors import _worker_init

    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["ghvppc.campaign._preload"])
    n, owner = min(workers, len(tasks)), (os.getpid(),)
    with ProcessPoolExecutor(n, mp_context=ctx, initializer=_worker_init, initargs=owner) as pool:
        for fut in as_completed([pool.submit(_search_task, t) for t in tasks]):
            finished(fut.result())
    return [done[c] for c in controllers]


def results_table(results: Sequence[SearchResult], sign: float = 1.0) -> list[dict[str, Any]]:
    """One plain row per controller."""
    return [r.as_row(sign) for r in results]


def evaluations_table(results: Sequence[SearchResult]) -> list[dict[str, Any]]:
    """Every evaluation of every controller, as plain rows."""
    rows = []
    for r in results:
        for i, ev in enumerate(r.evaluations):
            d = asdict(ev)
            m = d.pop("metrics")
            rows.append({"controller": r.controller, "order": i, **d, **m})
    return rows


def plot_tolerance(results: Sequence[SearchResult], metric: str, path: Any, unit: str = "") -> Any:
    """A metric against |amplitude| per controller; survived filled, failed hollow."""
    import matplotlib as mpl
    from matplotlib.figure import Figure  # pyplot-free: no backend switched, nothing registered

    from ghvppc.metrics import display_unit
    from ghvppc.plotting.style import write_figure

    scale, shown = display_unit(metric)  # angles in degrees on the plot
    fig = Figure(figsize=(7, 4.2))
    ax = fig.subplots()
    ys_all: list[float] = []
    colours = mpl.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, r in enumerate(results):
        col = colours[j % len(colours)]
        pts = sorted((abs(e.amplitude), scale * _metric(e, metric), e.survived)
                     for e in r.evaluations)  # fmt: skip
        if not pts:
            continue
        xs = [p[0] for p in pts]
        ys = [p[1] for p in pts]
        ys_all += [y for y in ys if math.isfinite(y)]
        ax.plot(xs, ys, "-", color=col, alpha=0.5, linewidth=1)
        ax.scatter([p[0] for p in pts if p[2]], [p[1] for p in pts if p[2]], color=col,
                   label=f"{r.controller} (tolerance {r.tolerance:.4g})")  # fmt: skip
        ax.scatter([p[0] for p in pts if not p[2]], [p[1] for p in pts if not p[2]],
                   facecolors="none", edgecolors=col)  # fmt: skip
        if math.isfinite(r.tolerance):
            ax.axvline(r.tolerance, color=col, linestyle=":", linewidth=1)
    ax.set_xlabel(f"|disturbance amplitude| [{unit}]" if unit else "|disturbance amplitude|")
    ax.set_ylabel(f"{metric} [{shown}]" if shown else metric)
    if ys_all and min(ys_all) > 0.0:
        ax.set_yscale("log")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Disturbance tolerance (filled: survived, hollow: failed)")
    fig.tight_layout()
    out = write_figure(fig, path, dpi=110, fmt="png")
    return out


def _metric(ev: Evaluation, metric: str) -> float:
    if metric == "peak_error_deg":
        return ev.peak_error_deg
    v = ev.metrics.get(metric)
    try:
        return float(v) if v is not None else math.nan
    except (TypeError, ValueError):
        return math.nan

"""Feasibility map of the paper's reentry: eq. (28) amplitude x elevon limit, per controller.

For each controller and each amplitude limit of the surfaces (a row), the largest
fraction ``s`` of eq. (28)'s amplitude (0.1 per sine, six coefficients scaled
together; ``s = 1`` is the paper's) at which ``paper-reentry`` is **feasible**:

1. the run terminates ``completed`` (no divergence beyond the health limits, no
   non-finite value),
2. every sample stays inside the aero database's fit range (the campaign's
   ``in_range``), and
3. the tracking errors (against the prefiltered command) stay inside the bounds:
   ``|e_i(t)| <= rho(t)`` on alpha, beta and mu for the whole run, with the
   prescribed-performance function of eq. (4) at the package defaults
   (``rho(t) = (rho_0 - rho_inf) exp(-l t) + rho_inf``, 5 deg -> 2 deg, ``l = 1/s``),
   the same yardstick for every controller; a PPC controller must in addition
   never leave its own funnel (the campaign's ``in_bounds``).

The search per row is the tolerance machinery's
(:func:`ghvppc.campaign.tolerance.bisect_tolerance`): ``s = 1`` first (a row that
survives it is feasible over the whole range), else bracketing by halving from 0.5
and bisection until ``hi - lo <= tol * hi``; ``lo`` is the boundary.  The scenario
runs as defined otherwise (its seeded 20 % structural draw included).  The limit
is the actuator amplitude limit of all three surfaces (the plant's
``actuators.limit_deg``; the controllers' own limit follows it), the rudder is far
from it on this run (beta = 0).

Beside it the static trim demand (:mod:`ghvppc.scenarios.trim_demand`) gives the
limit below which the command cannot be held statically somewhere along the
profile (the elevons saturate there; a short excursion can still be ridden out).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ghvppc.campaign.tolerance import Evaluation, bisect_tolerance

__all__ = [
    "COEFFICIENTS",
    "FeasibilityError",
    "FeasibilityMap",
    "FeasibilityRow",
    "feasibility_map",
    "static_boundary",
    "validate_request",
    "write_map",
]

#: eq. (28)'s perturbed coefficients
COEFFICIENTS = ("CD", "CY", "CL", "Cl", "Cm", "Cn")
#: eq. (4) defaults (rad, 1/s): the common error bound
RHO0, RHO_INF, RHO_L = math.radians(5.0), math.radians(2.0), 1.0
PAPER_POINT = (20.0, 1.0)  # (limit deg, amplitude fraction)
#: rows of the map: every 0.5 deg where the boundary lies (20-24), then every 1 deg to 35
_FINE = [20.0 + 0.5 * k for k in range(9)]  # literal-index: not a layout
_COARSE = [float(x) for x in range(25, 36)]  # literal-index: not a layout
DEFAULT_LIMITS_DEG: tuple[float, ...] = tuple(_FINE + _COARSE)


class FeasibilityError(ValueError):
    """Bad request (unknown controller, limit or tolerance out of range)."""


@dataclass
class FeasibilityRow:
    """Boundary of one controller at one surface limit.

    ``boundary`` is the largest amplitude fraction found feasible (``lo``; NaN if
    none), ``hi`` the smallest found infeasible (``inf`` if none up to 1).
    ``completes`` / ``completes_hi`` / ``completes_status`` are the same for the
    weaker criterion "completed and inside the aero fit range" (errors not judged).
    """

    controller: str
    limit_deg: float
    boundary: float
    hi: float
    status: str
    completes: float = math.nan
    completes_hi: float = math.inf
    completes_status: str = ""
    evaluations: list[Evaluation] = field(default_factory=list)


@dataclass
class FeasibilityMap:
    """Rows of every controller x limit, the static-trim curve and the definitions."""

    scenario: str
    controllers: list[str]
    limits_deg: list[float]
    tol: float
    rows: list[FeasibilityRow]
    static_scales: list[float]
    static_peak_deg: list[float]
    criterion: str
    #: per controller and criterion ("bounds", "completes"): the smallest surface limit
    #: (deg) that flies the full amplitude, bisected between the rows (``hi``), with the
    #: largest limit found not to (``lo``)
    full_amplitude_limit: dict[str, dict[str, tuple[float, float]]] = field(default_factory=dict)
    limit_tol_deg: float = 0.05
    #: package version and each controller's settings (at the paper's 20 deg), for provenance
    provenance: dict[str, Any] = field(default_factory=dict)

    def row(self, controller: str, limit_deg: float) -> FeasibilityRow:
        """The row of ``controller`` at ``limit_deg``."""
        for r in self.rows:
            if r.controller == controller and r.limit_deg == limit_deg:
                return r
        raise KeyError((controller, limit_deg))

    def min_limit_full_amplitude(self, controller: str, criterion: str = "bounds") -> float:
        """Smallest limit found to fly the paper's full amplitude (NaN if none)."""
        if controller in self.full_amplitude_limit:
            return self.full_amplitude_limit[controller][criterion][1]
        key = "boundary" if criterion == "bounds" else "completes"
        ok = [r.limit_deg for r in self.rows
              if r.controller == controller and getattr(r, key) >= 1.0]  # fmt: skip
        return min(ok) if ok else math.nan

    def markdown(self) -> str:
        """The map as a Markdown table (boundary in % of the paper's amplitude)."""
        head = (
            "| elevon limit (deg) | static trim limit (%) | " + " | ".join(self.controllers) + " |"
        )
        lines = [
            f"Feasibility of `{self.scenario}`: largest eq. (28) amplitude, in % of the "
            f"paper's 0.1 per sine, at which the run is feasible (bisection to "
            f"{100 * self.tol:g} % of the value; `100` = feasible at the paper's amplitude). "
            f"Each cell: **within bounds / completes**. Within bounds = {self.criterion} "
            "Completes = completed and inside the aero fit range, errors not judged.",
            "",
            head,
            "|" + "---|" * (2 + len(self.controllers)),
        ]
        for lim in self.limits_deg:
            cells = []
            for c in self.controllers:
                r = self.row(c, lim)
                cells.append(
                    _cell(r.boundary, r.hi, r.status) + " / "
                    + _cell(r.completes, r.completes_hi, r.completes_status)
                )  # fmt: skip
            st = static_boundary(self.static_scales, self.static_peak_deg, lim)
            lines.append(f"| {lim:g} | {_pct(st)} | " + " | ".join(cells) + " |")
        lines.append("")
        lines.append(
            "Static trim limit: the largest amplitude at which the static pitch-trim demand "
            "along the command profile stays within the limit "
            "(`ghvppc.scenarios.trim_demand`). Above it the command cannot be held statically "
            "somewhere along the profile; a controller may still ride a short excursion out "
            "with saturated elevons, so the flown boundary can lie above it."
        )
        lines.append("")
        lines.append(
            "Smallest surface limit that flies the paper's full amplitude (bisected between "
            f"the rows to {self.limit_tol_deg:g} deg; within bounds / completes): "
            + ", ".join(
                f"{c} {_deg(self.min_limit_full_amplitude(c, 'bounds'))} / "
                f"{_deg(self.min_limit_full_amplitude(c, 'completes'))}"
                for c in self.controllers
            )
            + "."
        )
        return "\n".join(lines) + "\n"

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (every evaluation included)."""
        return {
            "scenario": self.scenario,
            "controllers": self.controllers,
            "limits_deg": self.limits_deg,
            "tol": self.tol,
            "limit_tol_deg": self.limit_tol_deg,
            "criterion": self.criterion,
            "provenance": self.provenance,
            "paper_point": {"limit_deg": PAPER_POINT[0], "amplitude_fraction": PAPER_POINT[1]},
            "static_trim": {"scales": self.static_scales, "peak_deg": self.static_peak_deg},
            "full_amplitude_limit_deg": {
                c: {k: {"lo": _num(v[0]), "hi": _num(v[1])} for k, v in d.items()}
                for c, d in self.full_amplitude_limit.items()
            },
            "rows": [
                {
                    "controller": r.controller,
                    "limit_deg": r.limit_deg,
                    "boundary": _num(r.boundary),
                    "hi": _num(r.hi),
                    "status": r.status,
                    "completes": _num(r.completes),
                    "completes_hi": _num(r.completes_hi),
                    "completes_status": r.completes_status,
                    "evaluations": [
                        {k: _num(v) if isinstance(v, float) else v for k, v in asdict(e).items()}
                        for e in r.evaluations
                    ],
                }
                for r in self.rows
            ],
        }


def _num(v: float) -> float | str | None:
    if math.isnan(v):
        return None
    if math.isinf(v):
        return "inf"
    return v


def _cell(lo: float, hi: float, status: str) -> str:
    if status == "survives_all" or lo >= 1.0:
        return "100"
    if math.isnan(lo):
        return f"< {100 * hi:.1f}"
    return f"{100 * lo:.1f}" + (" (non-monotone)" if status == "non_monotone" else "")


def _pct(v: float) -> str:
    if math.isnan(v):
        return "0"
    return "100" if v >= 1.0 else f"{100 * v:.1f}"


def _deg(v: float) -> str:
    return "none up to the largest limit" if math.isnan(v) else f"{v:.2f} deg"


def static_boundary(scales: Sequence[float], peak_deg: Sequence[float], limit_deg: float) -> float:
    """Largest scale whose static trim peak is within ``limit_deg`` (linear interpolation)."""
    s = np.asarray(scales, dtype=float)
    p = np.asarray(peak_deg, dtype=float)
    if not p.size or p[0] > limit_deg:
        return math.nan
    for k in range(1, s.size):
        if p[k] > limit_deg:
            return float(s[k - 1] + (limit_deg - p[k - 1]) * (s[k] - s[k - 1]) / (p[k] - p[k - 1]))
    return float(s[-1])


def validate_request(
    controllers: Sequence[str], limits_deg: Sequence[float], tol: float, scenario: str
) -> None:
    """Raise :class:`FeasibilityError` for a request that cannot run (before any work)."""
    from ghvppc.scenarios.controllers import known_controller_names
    from ghvppc.scenarios.loader import ScenarioError, closest, load_scenario

    try:
        load_scenario(scenario)
    except ScenarioError as exc:
        raise FeasibilityError(str(exc).splitlines()[0]) from None
    known = list(known_controller_names())
    if not controllers:
        raise FeasibilityError("--controllers: at least one controller is needed")
    for c in controllers:
        if c not in known or c == "lqr":
            raise FeasibilityError(
                f"--controllers: unknown controller {c!r}{closest(c, known)} "
                f"(allowed: {', '.join(k for k in known if k != 'lqr')})"
            )
    if len(set(controllers)) != len(controllers):
        raise FeasibilityError("--controllers: each controller may appear once")
    if not limits_deg or any(not (math.isfinite(x) and 5.0 <= x <= 60.0) for x in limits_deg):
        raise FeasibilityError("--limits-deg: every limit must be in [5, 60] deg")
    if len(set(limits_deg)) != len(limits_deg):
        raise FeasibilityError("--limits-deg: each limit may appear once")
    if not (math.isfinite(tol) and 1e-4 <= tol <= 0.5):
        raise FeasibilityError(f"tolerance must be in [1e-4, 0.5] (fraction), got {tol}")


class _Case:
    """paper-reentry with the eq. (28) amplitudes scaled and the surface limit set."""

    def __init__(self, scenario: str, limit_deg: float) -> None:
        from ghvppc.scenarios.loader import load_scenario

        self.scenario = load_scenario(scenario)
        self.limit_deg = float(limit_deg)
        u = self.scenario.plant.uncertainty
        self.base = {k: float(getattr(u, k).amplitude) for k in COEFFICIENTS}

    def overrides(self, scale: float) -> dict[str, float]:
        ov = {f"plant.uncertainty.{k}.amplitude": a * scale for k, a in self.base.items()}
        ov["plant.actuators.limit_deg"] = self.limit_deg
        return ov

    def evaluate(self, controller: str, scale: float) -> Evaluation:
        from ghvppc.campaign.worker import in_database_range
        from ghvppc.control.diagnostics import G_OUTSIDE
        from ghvppc.simulate.api import build_run_spec
        from ghvppc.simulate.engine import run

        try:
            spec = build_run_spec(self.scenario, controller, overrides=self.overrides(scale))
            result = run(spec)
        except Exception as exc:  # a failed build/run is an infeasible point, with its reason
            return Evaluation(scale, False, f"error: {type(exc).__name__}: {exc}"[:200], math.nan)
        t = np.asarray(result.t)
        err = np.abs(np.asarray(result.error))
        rho = (RHO0 - RHO_INF) * np.exp(-RHO_L * t) + RHO_INF
        with np.errstate(invalid="ignore"):
            ratio = float(np.nanmax(err / rho[:, None])) if err.size else math.nan
        peak = float(np.degrees(np.nanmax(err))) if err.size else math.nan
        completed = result.termination == "completed"
        in_range = bool(in_database_range(result, spec))
        own = True
        if spec.is_ppc:
            outside = np.asarray(result.diag)[:, G_OUTSIDE : G_OUTSIDE + 3]
            own = not bool(np.any(np.nan_to_num(outside, nan=0.0) > 0.5))
        inside = bool(np.isfinite(ratio) and ratio <= 1.0)
        ok = completed and in_range and inside and own
        metrics = {
            "completes": bool(completed and in_range),
            "termination_time": float(result.termination_time),
            "in_range": in_range,
            "inside_rho": inside,
            "own_funnel": own,
            "max_error_over_rho": ratio,
        }
        return Evaluation(scale, ok, str(result.termination), peak, metrics)


def _bisect_scale(feasible: Any, tol: float) -> tuple[float, float, str]:
    """Boundary of ``feasible(s)`` on (0, 1]: 1 first, then halving from 0.5 and bisection."""
    if feasible(1.0):
        return 1.0, math.inf, "survives_all"
    # doubling from a survived point reaches the failed 1.0 (memoised), so it stops there
    lo, hi, status, hist = bisect_tolerance(feasible, 0.5, rel_tol=tol, max_expand=10)
    hi = min(hi, 1.0)
    if any(ok and a > hi for a, ok in hist):
        status = "non_monotone"
    return lo, hi, status


def _search(case: _Case, controller: str, tol: float) -> FeasibilityRow:
    evals: list[Evaluation] = []
    memo: dict[float, Evaluation] = {}

    def run(s: float) -> Evaluation:
        s = min(s, 1.0)
        if s not in memo:
            memo[s] = case.evaluate(controller, s)
            evals.append(memo[s])
        return memo[s]

    lo, hi, status = _bisect_scale(lambda s: run(s).survived, tol)
    clo, chi, cstatus = _bisect_scale(lambda s: bool(run(s).metrics.get("completes")), tol)
    return FeasibilityRow(controller, case.limit_deg, lo, hi, status, clo, chi, cstatus, evals)


def _full_amplitude_limit(
    scenario: str, controller: str, rows: list[FeasibilityRow], key: str, tol_deg: float
) -> tuple[float, float]:
    """``(lo, hi)``: largest limit not flying s = 1, smallest flying it (bisected)."""
    mine = sorted((r for r in rows if r.controller == controller), key=lambda r: r.limit_deg)
    val = "boundary" if key == "bounds" else "completes"
    ok = [r.limit_deg for r in mine if getattr(r, val) >= 1.0]
    if not ok:
        return (max(r.limit_deg for r in mine), math.nan)
    hi = min(ok)
    below = [r.limit_deg for r in mine if r.limit_deg < hi]
    if not below:
        return (math.nan, hi)
    lo = max(below)
    while hi - lo > tol_deg:
        mid = 0.5 * (lo + hi)
        ev = _Case(scenario, mid).evaluate(controller, 1.0)
        good = ev.survived if key == "bounds" else bool(ev.metrics.get("completes"))
        if good:
            hi = mid
        else:
            lo = mid
    return (lo, hi)


def feasibility_map(
    controllers: Sequence[str] = ("nppc", "ppc", "dsmc", "pid"),
    limits_deg: Sequence[float] = (
        20.0,
        20.5,
        21.0,
        21.5,
        22.0,
        22.5,
        23.0,
        23.5,
        24.0,
        25.0,
        27.0,
        30.0,
        35.0,
    ),
    *,
    scenario: str = "paper-reentry",
    tol: float = 0.01,
    static_points: int = 21,
    limit_tol_deg: float = 0.05,
    progress: Any = None,
) -> FeasibilityMap:
    """Map the feasible eq. (28) amplitude of every controller at every surface limit.

    Parameters
    ----------
    controllers : sequence of str
        Built-in controllers (default the paper's four).
    limits_deg : sequence of float
        Surface amplitude limits of the rows, deg (5-60); default
        :data:`DEFAULT_LIMITS_DEG` (20-24 every 0.5 deg, 25-35 every 1 deg).
    scenario : str
        Scenario with eq. (28) perturbations (default ``paper-reentry``).
    tol : float
        Bisection stop ``hi - lo <= tol * hi`` on the amplitude fraction.
    static_points : int
        Amplitude fractions (evenly from 0 to 1) of the static trim-demand curve.
    limit_tol_deg : float
        Bisection resolution of the smallest limit that flies the full amplitude, deg.
    progress : callable, optional
        ``progress(done, total, label)`` after each row.

    Returns
    -------
    FeasibilityMap
    """
    from ghvppc.scenarios.trim_demand import trim_demand

    controllers = list(controllers)
    limits = [float(x) for x in limits_deg]
    validate_request(controllers, limits, tol, scenario)
    if not (2 <= static_points <= 201):
        raise FeasibilityError("static_points must be in [2, 201]")
    scales = [float(s) for s in np.linspace(0.0, 1.0, static_points)]
    peaks = [math.degrees(trim_demand(scenario, s).peak()[0]) for s in scales]
    rows: list[FeasibilityRow] = []
    total = len(limits) * len(controllers)
    for lim in sorted(limits):
        case = _Case(scenario, lim)
        for c in controllers:
            rows.append(_search(case, c, tol))
            if progress is not None:
                progress(len(rows), total, f"{c} at {lim:g} deg")
    full = {
        c: {
            k: _full_amplitude_limit(scenario, c, rows, k, limit_tol_deg)
            for k in ("bounds", "completes")
        }
        for c in controllers
    }
    crit = (
        "completed (no divergence, no non-finite value), inside the aero fit range, and "
        "|e_alpha|, |e_beta|, |e_mu| <= rho(t) = 3 exp(-t) + 2 deg over the whole run "
        "(eq. 4 at the package defaults; PPC controllers also inside their own funnel)."
    )
    return FeasibilityMap(scenario, controllers, sorted(limits), tol, rows, scales, peaks, crit,
                          full, limit_tol_deg, _provenance(scenario, controllers))  # fmt: skip


def _provenance(scenario: str, controllers: Sequence[str]) -> dict[str, Any]:
    """Package version and the controllers' settings the map was computed with."""
    from ghvppc import __version__
    from ghvppc.simulate.api import build_run_spec

    case = _Case(scenario, PAPER_POINT[0])
    out: dict[str, Any] = {"package_version": __version__, "controllers": {}}
    for c in controllers:
        try:
            spec = build_run_spec(case.scenario, c, overrides=case.overrides(1.0))
            out["controllers"][c] = json.loads(spec.attrs["parameters"])["controller"]
        except Exception as exc:  # provenance only; never fails the map
            out["controllers"][c] = f"unavailable: {type(exc).__name__}"
    return out


def write_map(fmap: FeasibilityMap, folder: str | Path) -> list[Path]:
    """Write ``feasibility.json``, ``feasibility.csv``, ``feasibility.md``, ``feasibility.png``."""
    from ghvppc.results.io import write_atomic

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    doc = json.dumps(fmap.as_dict(), indent=2) + "\n"
    out.append(write_atomic(folder / "feasibility.json", lambda p: p.write_text(doc)))

    def csv_writer(p: Path) -> None:
        with p.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["controller", "limit_deg", "amplitude_percent", "feasible", "termination",
                        "termination_time_s", "peak_error_deg", "max_error_over_rho",
                        "in_range", "own_funnel", "order"])  # fmt: skip
            for r in fmap.rows:
                for i, e in enumerate(r.evaluations):
                    m = e.metrics
                    ratio = m.get("max_error_over_rho", math.nan)
                    w.writerow([r.controller, f"{r.limit_deg:g}", f"{100 * e.amplitude:.4f}",
                                e.survived, e.termination, m.get("termination_time", ""),
                                f"{e.peak_error_deg:.6g}", f"{ratio:.6g}",
                                m.get("in_range", ""), m.get("own_funnel", ""), i])  # fmt: skip

    out.append(write_atomic(folder / "feasibility.csv", csv_writer))
    md = "# Feasibility map of paper-reentry\n\n" + fmap.markdown()
    md += "\n![feasible region per controller](feasibility.png)\n"
    out.append(write_atomic(folder / "feasibility.md", lambda p: p.write_text(md)))
    out.append(plot_map(fmap, folder / "feasibility.png"))
    return out


def plot_map(fmap: FeasibilityMap, path: str | Path) -> Path:
    """Feasible region per controller (amplitude % vs limit), static-trim limit, paper's point."""
    from matplotlib.figure import Figure  # pyplot-free: no backend switched, nothing registered

    from ghvppc.plotting.style import write_figure

    n = len(fmap.controllers)
    cols = 2 if n > 1 else 1
    nrows = math.ceil(n / cols)
    fig = Figure(figsize=(4.6 * cols, 3.6 * nrows))
    axes = fig.subplots(nrows, cols, squeeze=False, sharex=True, sharey=True)
    lims = np.array(fmap.limits_deg)
    st = np.array([static_boundary(fmap.static_scales, fmap.static_peak_deg, x) for x in lims])
    # zoom on the boundary: everything below y_lo is feasible for every controller and limit
    lowest = min([r.boundary for r in fmap.rows if not math.isnan(r.boundary)] or [0.0])
    lowest = min(lowest, float(np.nanmin(st)) if np.any(np.isfinite(st)) else 0.0)
    y_lo = max(0.0, 10.0 * math.floor((100.0 * lowest - 10.0) / 10.0))
    for k, c in enumerate(fmap.controllers):
        ax = axes[k // cols][k % cols]
        b = np.array([fmap.row(c, x).boundary for x in lims])
        b = np.where(np.isnan(b), 0.0, np.minimum(b, 1.0)) * 100
        cb = np.array([fmap.row(c, x).completes for x in lims])
        cb = np.where(np.isnan(cb), 0.0, np.minimum(cb, 1.0)) * 100
        ax.fill_between(lims, b, cb, color="tab:orange", alpha=0.35,
                        label="completes, errors beyond the bounds")  # fmt: skip
        ax.fill_between(lims, 0, b, color="tab:green", alpha=0.3, label="within bounds")
        ax.plot(lims, b, "-o", color="tab:green", markersize=3)
        for x in lims:
            r = fmap.row(c, x)
            ok = [100 * e.amplitude for e in r.evaluations if e.survived]
            bad = [100 * e.amplitude for e in r.evaluations if not e.survived]
            ax.scatter([x] * len(ok), ok, s=8, color="tab:green", zorder=3)
            ax.scatter([x] * len(bad), bad, s=8, facecolors="none", edgecolors="tab:red",
                       zorder=3)  # fmt: skip
        ax.plot(lims, np.where(np.isnan(st), 0, st * 100), "k--", linewidth=1,
                label="static trim limit")  # fmt: skip
        ax.plot([PAPER_POINT[0]], [100 * PAPER_POINT[1]], "r*", markersize=12,
                label="paper (20 deg, 100 %)")  # fmt: skip
        ax.set_title(c)
        ax.set_ylim(y_lo, 102)
        ax.grid(True, alpha=0.3)
        if k % cols == 0:
            ax.set_ylabel("eq. (28) amplitude [% of 0.1]")
        if k // cols == nrows - 1:
            ax.set_xlabel("surface amplitude limit [deg]")
    for k in range(n, nrows * cols):
        axes[k // cols][k % cols].axis("off")
    axes[0][0].legend(fontsize=7, loc="lower right")
    below = f"; every boundary lies above {y_lo:g} %" if y_lo > 0 else ""
    fig.suptitle(f"{fmap.scenario}: feasible region (dots: runs within bounds; hollow: not)"
                 f"{below}", fontsize=10)  # fmt: skip
    fig.tight_layout()
    out = write_figure(fig, path, dpi=110, fmt="png")
    return out

"""Figures of a tuning study (history) and of a benchmark (Pareto view).

Built on :class:`matplotlib.figure.Figure` (no pyplot state), written atomically.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["history_figure", "pareto_figure"]

_MARKERS = {"nppc": "o", "ppc": "s", "dsmc": "^", "pid": "D", "lqr": "v"}


def _save(fig: Any, path: Path) -> Path:
    from ghvppc.plotting.style import write_figure

    return write_figure(fig, path, dpi=120)


def history_figure(frame: Any, path: str | Path, title: str = "") -> Path:
    """Objective of every finished trial and the running best against the trial number."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 4.0), layout="constrained")
    ax = fig.add_subplot()
    done = frame[frame["state"] == "COMPLETE"].sort_values("number")
    if len(done):
        n = done["number"].to_numpy()
        v = done["value"].to_numpy(dtype=float)
        ok = done.get("attr.termination")
        failed = np.zeros(len(done), bool) if ok is None else (ok.to_numpy() != "completed")
        ax.plot(n[~failed], v[~failed], ".", color="0.5", label="trial")
        if np.any(failed):
            ax.plot(n[failed], v[failed], "x", color="tab:red", label="did not complete (penalty)")
        ax.step(n, np.minimum.accumulate(v), where="post", color="tab:blue", label="best so far")
        if np.all(v > 0):
            ax.set_yscale("log")
    ax.set_xlabel("trial number")
    ax.set_ylabel("objective (dimensionless)")
    ax.set_title(title, fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, Path(path))


def _pareto_mask(points: np.ndarray) -> np.ndarray:
    """Rows not dominated by any other (all objectives minimised)."""
    n = points.shape[0]
    keep = np.ones(n, dtype=bool)
    for i in range(n):
        if not keep[i]:
            continue
        dom = np.all(points <= points[i], axis=1) & np.any(points < points[i], axis=1)
        if np.any(dom):
            keep[i] = False
    return keep


def pareto_figure(
    trials: Mapping[str, Any],
    tuned: Mapping[str, Mapping[str, Any]],
    path: str | Path,
    title: str = "",
) -> Path:
    """Error overshoot vs error settling time, colour = surface total variation.

    Left: every completed trial, the non-dominated front (overshoot, settling) per
    controller as a line; right: overshoot against surface total variation.

    Parameters
    ----------
    trials : mapping
        ``{controller: trials frame}`` (completed trials with ``attr.err_overshoot_pct``,
        ``attr.err_settling_time``, ``attr.total_variation_deg``).
    tuned : mapping
        ``{controller: terms of the tuned run}`` (the same keys without ``attr.``).
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 4.6), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    cols = ("attr.err_overshoot_pct", "attr.err_settling_time", "attr.total_variation_deg")
    all_tv: list[float] = []
    for frame in trials.values():
        if all(c in frame for c in cols):
            all_tv += [float(x) for x in frame[cols[2]].dropna()]
    from matplotlib.colors import LogNorm

    pos = [v for v in all_tv if v > 0.0]
    norm = LogNorm(min(pos), max(pos)) if len(pos) > 1 and min(pos) < max(pos) else None
    sc_obj = None
    for ctrl, frame in trials.items():
        if not all(c in frame for c in cols):
            continue
        f = frame[(frame["state"] == "COMPLETE") & (frame["attr.termination"] == "completed")]
        f = f.dropna(subset=list(cols))
        if not len(f):
            continue
        pts = f[list(cols)].to_numpy(dtype=float)
        mk = _MARKERS.get(ctrl, "o")
        sc_obj = ax1.scatter(
            pts[:, 1], pts[:, 0], c=pts[:, 2], cmap="viridis", norm=norm,
            marker=mk, s=14, alpha=0.55, linewidths=0,
        )  # fmt: skip
        front = _pareto_mask(pts[:, :2])  # the front of the plotted pair
        order = np.argsort(pts[front, 1])
        ax1.plot(pts[front, 1][order], pts[front, 0][order], "-", lw=0.8, label=f"{ctrl} front")
        ax2.scatter(pts[:, 2], pts[:, 0], c="0.6", marker=mk, s=10, alpha=0.5, linewidths=0)
    for ctrl, terms in tuned.items():
        x = terms.get("err_settling_time")
        y = terms.get("err_overshoot_pct")
        tv = terms.get("total_variation_deg")
        mk = _MARKERS.get(ctrl, "o")
        if x is not None and y is not None and math.isfinite(x) and math.isfinite(y):
            ax1.scatter([x], [y], marker=mk, s=90, facecolors="none", edgecolors="k", lw=1.5)
            ax1.annotate(ctrl.upper(), (x, y), xytext=(5, 5), textcoords="offset points")
        if tv is not None and y is not None:
            ax2.scatter([tv], [y], marker=mk, s=90, facecolors="none", edgecolors="k", lw=1.5)
            ax2.annotate(ctrl.upper(), (tv, y), xytext=(5, 5), textcoords="offset points")
    ax1.set_xlabel("error 2 % settling time after the step, s")
    ax1.set_ylabel("error overshoot, % of the step")
    ax1.set_xscale("log")
    for ax in (ax1, ax2):
        ax.set_yscale("symlog", linthresh=1.0)
        ax.set_ylim(bottom=0.0)
    ax2.set_xscale("log")
    ax1.grid(True, alpha=0.3)
    ax1.legend(fontsize=7)
    ax2.set_xlabel("surface total variation (sum of |delta change|), deg")
    ax2.set_ylabel("error overshoot, % of the step")
    ax2.grid(True, alpha=0.3)
    if sc_obj is not None:
        fig.colorbar(sc_obj, ax=ax1, label="surface total variation, deg")
    fig.suptitle(title + " (black rings: tuned; markers: o NPPC, s PPC, ^ DSMC, D PID)", fontsize=9)
    return _save(fig, Path(path))

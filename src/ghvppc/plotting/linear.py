"""Bode and Nichols plots of the loops of :func:`ghvppc.scenarios.linear.loop_analysis`."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["loop_figure"]


def loop_figure(analyses: Sequence[Any], path: str | Path, w_min: float = 1e-2,
                w_max: float = 1e3) -> Path:  # fmt: skip
    """Bode (magnitude, phase) and Nichols chart of every broken loop; margins marked.

    Parameters
    ----------
    analyses : sequence of LoopAnalysis
        One per controller.
    path : path
        Output file (PNG, PDF or SVG by suffix), written atomically.
    w_min, w_max : float
        Frequency range, rad/s.
    """
    import matplotlib as mpl
    from matplotlib.figure import Figure  # pyplot-free: no backend switched, nothing registered

    from ghvppc.plotting.style import write_figure

    w = np.logspace(math.log10(w_min), math.log10(w_max), 800)
    fig = Figure(figsize=(11, 6.5))
    gs = fig.add_gridspec(2, 2, width_ratios=(1.25, 1.0))
    ax_m = fig.add_subplot(gs[0, 0])
    ax_p = fig.add_subplot(gs[1, 0], sharex=ax_m)
    ax_n = fig.add_subplot(gs[:, 1])
    styles = ("-", "--", ":")
    colours = mpl.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, an in enumerate(analyses):
        col = colours[j % len(colours)]
        for i, (L, lp) in enumerate(zip(an.loop_tfs, an.loops, strict=True)):
            resp = L(1j * w)
            h = np.asarray(resp).reshape(-1)
            mag_db = 20 * np.log10(np.abs(h))
            ph = np.degrees(np.unwrap(np.angle(h)))
            # shift the phase branch so that it sits near -180 at the gain crossover
            if math.isfinite(lp.phase_crossover_freq):
                k = int(np.argmin(np.abs(w - lp.phase_crossover_freq)))
                ph -= 360.0 * round((ph[k] + 180.0 - lp.phase_margin_deg) / 360.0)
            label = (
                f"{an.controller} {lp.name}: PM {lp.phase_margin_deg:.0f} deg, "
                f"DM {1e3 * lp.delay_margin:.0f} ms, GM- {lp.gain_margin_lower:.2f}"
            )
            ax_m.semilogx(w, mag_db, styles[i], color=col, label=label)
            ax_p.semilogx(w, ph, styles[i], color=col)
            ax_n.plot(ph, mag_db, styles[i], color=col)
            if math.isfinite(lp.phase_crossover_freq):
                ax_m.plot(lp.phase_crossover_freq, 0.0, "o", color=col, markersize=4)
    ax_m.axhline(0.0, color="k", linewidth=0.8)
    ax_p.axhline(-180.0, color="k", linewidth=0.8)
    ax_m.set_ylabel("|L(jw)| [dB]")
    ax_p.set_ylabel("phase of L(jw) [deg]")
    ax_p.set_xlabel("frequency w [rad/s]")
    ax_n.plot([-180.0], [0.0], "r+", markersize=14, mew=2)
    ax_n.set_xlabel("phase of L(jw) [deg]")
    ax_n.set_ylabel("|L(jw)| [dB]")
    ax_n.set_title("Nichols (critical point +)", fontsize=9)
    for ax in (ax_m, ax_p, ax_n):
        ax.grid(True, which="both", alpha=0.3)
    ax_m.legend(fontsize=7, loc="upper right")
    names = ", ".join(sorted({an.scenario for an in analyses}))
    fig.suptitle(f"Loops broken at the actuator input (others closed), trim point of {names}",
                 fontsize=10)  # fmt: skip
    fig.tight_layout()
    out = write_figure(fig, path, dpi=110)
    return out

"""Figures of the three-channel reentry tracking study (paper Figs 12-17)."""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ghvppc.metrics.core import CHANNELS, DEFAULT_AMPLITUDE_LIMIT, SURFACES, as_dataset
from ghvppc.plotting.figures import (
    as_datasets,
    draw_bounds,
    ordered,
    plot_controllers,
    select_figures,
    series,
    termination,
)
from ghvppc.plotting.style import (
    CHANNEL_SYMBOL,
    DEFAULT_DPI,
    DEFAULT_FORMATS,
    RAD2DEG,
    controller_style,
    figure_legend,
    figure_title,
    min_span,
    new_figure,
    plot_line,
    rc_style,
    save_figure,
    stem,
)

__all__ = ["REENTRY_FIGURES", "plot_reentry"]

_CHANNEL_NAME = {"alpha": "pitch", "beta": "yaw", "mu": "roll"}
_SURFACE_NAME = {"delta_e": "left elevon", "delta_a": "right elevon", "delta_r": "rudder"}
_ERROR_FIG = {"alpha": 13, "beta": 14, "mu": 15}
#: the figures of :func:`plot_reentry` (file-name parts after the prefix)
REENTRY_FIGURES: tuple[str, ...] = (
    "fig12a_commands", "fig12b_trajectory", "fig13_error_alpha", "fig14_error_beta",
    "fig15_error_mu", "fig16_virtual_errors", "fig17_deflections",
)  # fmt: skip


def plot_reentry(
    results: Mapping[str, Any],
    nominal: Any | None,
    out_dir: str | Path,
    prefix: str = "reentry",
    title: str | None = None,
    *,
    primary: str = "nppc",
    deflection_controllers: Sequence[str] | None = None,
    amplitude_limit: float = DEFAULT_AMPLITUDE_LIMIT,
    formats: Sequence[str] = DEFAULT_FORMATS,
    dpi: int = DEFAULT_DPI,
    only: Collection[str] | None = None,
) -> list[Path]:
    """Figs 12-17 of the reentry study.

    Parameters
    ----------
    results : mapping controller name -> Dataset (or SimulationResult)
        The perturbed reentry runs, e.g. ``{"nppc": ..., "dsmc": ..., "pid": ...}``.
    nominal : Dataset or SimulationResult, optional
        The nominal (unperturbed) run for Fig 12; without it the commands and the
        trajectory of ``results[primary]`` (or of the first run) are shown and the
        title says so.
    out_dir, prefix, title, formats, dpi
        As in :func:`ghvppc.plotting.plot_step_family`.  Files:
        ``<prefix>_fig12a_commands``, ``<prefix>_fig12b_trajectory``,
        ``<prefix>_fig13_error_alpha``, ``<prefix>_fig14_error_beta``,
        ``<prefix>_fig15_error_mu``, ``<prefix>_fig16_virtual_errors``,
        ``<prefix>_fig17_deflections`` (each ``.png`` and ``.pdf``).
    primary : str
        Controller whose bounds are drawn on Figs 13-15 for all controllers (``nppc``).
    deflection_controllers : sequence of str, optional
        Controllers drawn on Fig 17; default ``[primary]`` if present, else all.
    amplitude_limit : float
        Deflection limit, rad; drawn as lines on Fig 17 when a deflection exceeds
        half of it.
    only : collection of str, optional
        Draw only these figures (names in :data:`REENTRY_FIGURES`); default all.  The
        figures are independent: separate calls (or processes) give the same files.

    Returns
    -------
    list of Path
        Written files.  Fig 16 is skipped when no run has virtual errors ``eps_*``.
    """
    want = select_figures(only, REENTRY_FIGURES)
    res = as_datasets(results)
    keys = ordered(res, primary)
    ref_name = primary if primary in res else (keys[0] if keys else None)
    nom = as_dataset(nominal) if nominal is not None else None
    traj = nom if nom is not None else (res[ref_name] if ref_name is not None else None)
    if nom is not None:
        nom_ctrl = str(nom.attrs.get("controller", "") or "")
        traj_note = f" (nominal, unperturbed plant{', ' + nom_ctrl if nom_ctrl else ''})"
    else:
        traj_note = f" ({ref_name} run)" if ref_name else ""
    all_ds: list[Any] = list(res.values()) + ([nom] if nom is not None else [])
    paths: list[Path] = []

    def _save(fig: Any, name: str) -> None:
        paths.extend(save_figure(fig, out_dir, stem(prefix, name), formats=formats, dpi=dpi))

    with rc_style():
        if traj is not None:
            # ---- Fig 12(a): commands
            if "fig12a_commands" in want:
                fig, ax = new_figure(3, 1, figsize=(7.0, 6.6))
                for row, ch in enumerate(CHANNELS):
                    a = ax[row, 0]
                    sym = CHANNEL_SYMBOL[ch]
                    s = series(traj, f"{ch}_cmd")
                    if s is not None:
                        a.plot(
                            s[0], RAD2DEG * s[1], color="k", lw=1.4, label="command (prefiltered)"
                        )
                    y = series(traj, ch)
                    if y is not None:
                        plot_line(
                            a,
                            y[0],
                            RAD2DEG * y[1],
                            {
                                "color": "#d62728",
                                "lw": 1.0,
                                "ls": "--",
                                "label": "response (nominal plant)"
                                if nom is not None
                                else "response",
                            },
                            termination=termination(traj),
                        )
                    a.set_ylabel(f"${sym}$ (deg)")
                    min_span(a)  # a channel held at 0 shows flat, not 1e-5 deg at full scale
                ax[2, 0].set_xlabel("time (s)")
                fig.suptitle(
                    figure_title(f"Fig. 12(a)  Reentry commands{traj_note}", title, all_ds)
                )
                figure_legend(fig, ax)
                _save(fig, "fig12a_commands")

            # ---- Fig 12(b): trajectory
            if "fig12b_trajectory" in want:
                fig, ax = new_figure(1, 2, figsize=(11.0, 4.2), sharex=False)
                h, xx, yy = series(traj, "h"), series(traj, "x"), series(traj, "y")
                if h is not None:
                    plot_line(ax[0, 0], h[0], h[1] / 1e3, {"color": "k", "lw": 1.4},
                              termination=termination(traj))  # fmt: skip
                ax[0, 0].set_xlabel("time (s)")
                ax[0, 0].set_ylabel("altitude h (km)")
                ax[0, 0].set_title("altitude")
                if xx is not None and yy is not None:
                    ok = np.isfinite(xx[1]) & np.isfinite(yy[1])
                    ax[0, 1].plot(xx[1][ok] / 1e3, yy[1][ok] / 1e3, color="k", lw=1.4)
                    if np.any(ok):
                        ax[0, 1].plot(xx[1][ok][0] / 1e3, yy[1][ok][0] / 1e3, "o", color="k",
                                      ms=4, label="start")  # fmt: skip
                ax[0, 1].set_xlabel("north x (km)")
                ax[0, 1].set_ylabel("east y (km)")
                ax[0, 1].set_title("ground track")
                fig.suptitle(
                    figure_title(f"Fig. 12(b)  Reentry trajectory{traj_note}", title, all_ds)
                )
                figure_legend(fig, ax)
                _save(fig, "fig12b_trajectory")

        # ---- Figs 13-15: errors with the primary's bounds
        for ch in CHANNELS:
            if f"fig{_ERROR_FIG[ch]}_error_{ch}" not in want:
                continue
            sym = CHANNEL_SYMBOL[ch]
            fig, ax = new_figure(figsize=(7.0, 4.2))
            a = ax[0, 0]
            plot_controllers(a, res, keys, f"e_{ch}", RAD2DEG)
            if primary in res:
                lab = f"{controller_style(primary)['label']} bounds " + r"$\rho_L$, $\rho_U$"
                draw_bounds(a, res[primary], ch, label=lab)
            a.axhline(0.0, color="0.5", lw=0.6)
            a.set_xlabel("time (s)")
            a.set_ylabel(f"$e_{{{sym}}}$ (deg)")
            figure_legend(fig, ax)
            fig.suptitle(
                figure_title(
                    f"Fig. {_ERROR_FIG[ch]}  {_CHANNEL_NAME[ch]} tracking error $e_{{{sym}}}$",
                    title,
                    all_ds,
                )
            )
            _save(fig, f"fig{_ERROR_FIG[ch]}_error_{ch}")

        # ---- Fig 16: virtual errors
        ppc_keys = [k for k in keys if any(f"eps_{c}" in res[k].variables for c in CHANNELS)]
        if ppc_keys and "fig16_virtual_errors" in want:
            fig, ax = new_figure(3, 1, figsize=(7.0, 6.6))
            for row, ch in enumerate(CHANNELS):
                a = ax[row, 0]
                sym = CHANNEL_SYMBOL[ch]
                plot_controllers(a, res, ppc_keys, f"eps_{ch}")
                a.axhline(0.0, color="0.5", lw=0.6)
                a.set_ylabel(rf"$\varepsilon_{{{sym}}}$ (-)")
            ax[2, 0].set_xlabel("time (s)")
            fig.suptitle(figure_title("Fig. 16  Virtual errors", title, all_ds))
            figure_legend(fig, ax)
            _save(fig, "fig16_virtual_errors")

        # ---- Fig 17: deflections
        if deflection_controllers is None:
            defl = [primary] if primary in res else keys
        else:
            defl = [k for k in deflection_controllers if k in res]
        if defl and "fig17_deflections" in want:
            fig, ax = new_figure(3, 1, figsize=(7.0, 6.6))
            lim = RAD2DEG * amplitude_limit
            for row, surf in enumerate(SURFACES):
                a = ax[row, 0]
                sym = CHANNEL_SYMBOL[surf]
                peak = 0.0
                for i, k in enumerate(defl):
                    s = series(res[k], surf)
                    if s is not None:
                        d = RAD2DEG * s[1]
                        plot_line(a, s[0], d, controller_style(k, i),
                                  termination=termination(res[k]))  # fmt: skip
                        fin = d[np.isfinite(d)]
                        peak = max(peak, float(np.max(np.abs(fin)))) if fin.size else peak
                if peak > 0.5 * lim:
                    for sgn in (-1.0, 1.0):
                        a.axhline(sgn * lim, color="0.3", lw=0.8, ls=":",
                                  label="limit" if sgn > 0 else None)  # fmt: skip
                a.set_ylabel(f"${sym}$ (deg)")
                a.set_title(f"{_SURFACE_NAME[surf]} ${sym}$")
                min_span(a)
            ax[2, 0].set_xlabel("time (s)")
            fig.suptitle(figure_title("Fig. 17  Actual control-surface deflections", title, all_ds))
            figure_legend(fig, ax)
            _save(fig, "fig17_deflections")
    return paths

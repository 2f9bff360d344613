"""Figures of the pitch-manoeuvre study (paper Figs 6-11).

Every function takes datasets as written by
:meth:`ghvppc.results.result.SimulationResult.to_xarray` (or the results themselves),
writes PNG and PDF files atomically into ``out_dir`` and returns the written paths.
Angles are plotted in degrees.  Runs that terminated early (shorter series, NaN tail
sample) are drawn up to their last finite sample and marked with an ``x``.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ghvppc.metrics.core import as_dataset
from ghvppc.plotting.style import (
    CHANNEL_SYMBOL,
    DEFAULT_DPI,
    DEFAULT_FORMATS,
    RAD2DEG,
    controller_style,
    figure_legend,
    figure_title,
    format_amplitude,
    new_figure,
    plot_line,
    rc_style,
    save_figure,
    stem,
)

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

__all__ = ["STEP_FIGURES", "plot_shock_study", "plot_step_family"]

#: the figures of :func:`plot_step_family` (file-name parts after the prefix)
STEP_FIGURES: tuple[str, ...] = (
    "fig06_response", "fig07_error", "fig08_elevons", "fig09_virtual_error",
)  # fmt: skip

FloatArray = NDArray[np.float64]


# =========================================================================== helpers
def series(ds: Any, name: str) -> tuple[FloatArray, FloatArray] | None:
    """``(time, values)`` of a variable, or ``None`` if the dataset lacks it."""
    if name not in ds.variables:
        return None
    t = np.asarray(ds["time"].values, dtype=np.float64)
    return t, np.asarray(ds[name].values, dtype=np.float64)


def plot_controllers(
    ax: Axes, res: Mapping[str, Any], keys: Sequence[str], name: str, scale: float = 1.0
) -> None:
    """Draw ``scale`` times variable ``name`` of each controller in ``keys`` (in that order).

    Each line has its controller's style (:func:`~ghvppc.plotting.style.controller_style`,
    ``i``-th fallback colour) and its run's termination mark; a dataset without the
    variable is skipped.
    """
    for i, k in enumerate(keys):
        s = series(res[k], name)
        if s is not None:
            plot_line(
                ax, s[0], scale * s[1], controller_style(k, i), termination=termination(res[k])
            )


def termination(ds: Any) -> str:
    """``termination_reason`` attribute (``completed`` if absent)."""
    return str(ds.attrs.get("termination_reason", "completed"))


def as_datasets(results: Mapping[str, Any]) -> dict[str, Any]:
    """Convert every value (Dataset or SimulationResult) to a Dataset, keeping the order."""
    return {str(k): as_dataset(v) for k, v in results.items()}


def ordered(results: Mapping[str, Any], primary: str) -> list[str]:
    """Controller keys with ``primary`` drawn last (on top)."""
    keys = [k for k in results if k != primary]
    return keys + ([primary] if primary in results else [])


def draw_bounds(
    ax: Axes,
    ds: Any,
    ch: str,
    *,
    scale: float = RAD2DEG,
    color: str = "k",
    label: str | None = r"bounds $\rho_L$, $\rho_U$",
    fill: bool = True,
) -> bool:
    """Draw ``rho_lower_ch`` and ``rho_upper_ch`` of ``ds``; ``False`` if it has none."""
    lo, up = series(ds, f"rho_lower_{ch}"), series(ds, f"rho_upper_{ch}")
    if lo is None or up is None:
        return False
    t = lo[0]
    ax.plot(t, scale * lo[1], color=color, linestyle="--", linewidth=1.0, label=label)
    ax.plot(t, scale * up[1], color=color, linestyle="--", linewidth=1.0)
    if fill:
        ok = np.isfinite(lo[1]) & np.isfinite(up[1])
        ax.fill_between(t, scale * lo[1], scale * up[1], where=ok, color=color, alpha=0.06, lw=0)
    return True


def reset_times(ds: Any, ch: str) -> FloatArray:
    """Times of the PCR resets of channel ``ch`` (empty if none or not a PPC run)."""
    s = series(ds, f"pcr_reset_{ch}")
    if s is None:
        return np.zeros(0)
    t, r = s
    return t[np.isfinite(r) & (r > 0.5)]


def mark_resets(ax: Axes, times: FloatArray, color: str, label: str | None) -> None:
    """Vertical dotted lines at the reset times (one legend entry)."""
    for k, tr in enumerate(times):
        ax.axvline(
            float(tr), color=color, linestyle=":", linewidth=1.0, label=label if k == 0 else None
        )


def _finish(ax: Axes, ylabel: str, *, xlabel: bool = True) -> None:
    ax.set_ylabel(ylabel)
    if xlabel:
        ax.set_xlabel("time (s)")


def select_figures(only: Collection[str] | None, names: Sequence[str]) -> frozenset[str]:
    """The figures to draw: ``names`` (all), or ``only`` (each of them one of ``names``).

    Raises
    ------
    ValueError
        For a name not in ``names`` (one line naming the valid ones).
    """
    if only is None:
        return frozenset(names)
    chosen = [only] if isinstance(only, str) else list(only)
    bad = [n for n in chosen if n not in names]
    if bad:
        raise ValueError(f"only: unknown figure {bad[0]!r}; valid: {', '.join(names)}")
    return frozenset(chosen)


def termination_note(ds: Any) -> str:
    """``""`` for a completed run, else ``" [<reason> at <t> s]"``."""
    reason = termination(ds)
    if reason == "completed":
        return ""
    t_end = ds.attrs.get("termination_time")
    if t_end is None or not np.isfinite(float(t_end)):
        return f" [{reason}]"
    return f" [{reason} at {float(t_end):.2f} s]"


# =========================================================================== Figs 6-9
def plot_step_family(
    results: Mapping[str, Any],
    out_dir: str | Path,
    prefix: str = "step",
    title: str | None = None,
    *,
    channel: str = "alpha",
    primary: str = "nppc",
    formats: Sequence[str] = DEFAULT_FORMATS,
    dpi: int = DEFAULT_DPI,
    only: Collection[str] | None = None,
) -> list[Path]:
    """Figs 6-9 of the step test: responses, errors with bounds, elevons, virtual error.

    Parameters
    ----------
    results : mapping controller name -> Dataset (or SimulationResult)
        E.g. ``{"nppc": ..., "dsmc": ..., "pid": ...}``; any names are accepted
        (known ones get the paper's labels), drawn in the mapping's order with
        ``primary`` on top.
    out_dir : path
        Output folder (created if needed).
    prefix : str
        File-name prefix: files are ``<prefix>_fig06_response.<fmt>``,
        ``<prefix>_fig07_error``, ``<prefix>_fig08_elevons``,
        ``<prefix>_fig09_virtual_error``.
    title : str, optional
        Appended to every figure title (e.g. ``"pitch step 5 deg, aero: nominal"``);
        default from the ``scenario``/``aero_variant`` attributes.
    channel : str
        Stepped channel (``alpha`` in the paper).
    primary : str
        Controller whose bounds rho_L, rho_U are drawn in Fig 7 (``nppc``).
    formats, dpi
        Output formats and raster resolution.
    only : collection of str, optional
        Draw only these figures (names in :data:`STEP_FIGURES`, e.g. ``"fig07_error"``);
        default all.  The figures are independent of each other: drawing them in
        separate calls (or processes) gives the same files.

    Returns
    -------
    list of Path
        Written files.  Fig 9 is skipped when no run has ``eps_<channel>``.
    """
    want = select_figures(only, STEP_FIGURES)
    res = as_datasets(results)
    keys = ordered(res, primary)
    sym = CHANNEL_SYMBOL.get(channel, channel)
    paths: list[Path] = []
    with rc_style():
        # ---- Fig 6: responses with the command
        if "fig06_response" in want:
            fig, ax = new_figure(figsize=(7.0, 4.2))
            a = ax[0, 0]
            plot_controllers(a, res, keys, channel, RAD2DEG)
            ref = res.get(primary) if primary in res else next(iter(res.values()), None)
            cmd = series(ref, f"{channel}_cmd") if ref is not None else None
            if cmd is not None:
                a.plot(cmd[0], RAD2DEG * cmd[1], color="k", linestyle=":", lw=1.3, label="command")
            fig.suptitle(figure_title(f"Fig. 6  Step responses of ${sym}$", title, res))
            _finish(a, f"${sym}$ (deg)")
            figure_legend(fig, ax)
            paths += save_figure(
                fig, out_dir, stem(prefix, "fig06_response"), formats=formats, dpi=dpi
            )

        # ---- Fig 7: errors with the primary's bounds
        if "fig07_error" in want:
            fig, ax = new_figure(figsize=(7.0, 4.2))
            a = ax[0, 0]
            plot_controllers(a, res, keys, f"e_{channel}", RAD2DEG)
            if primary in res:
                lab = f"{controller_style(primary)['label']} bounds " + r"$\rho_L$, $\rho_U$"
                draw_bounds(a, res[primary], channel, label=lab)
            a.axhline(0.0, color="0.5", lw=0.6)
            fig.suptitle(figure_title(f"Fig. 7  Tracking errors $e_{{{sym}}}$", title, res))
            _finish(a, f"$e_{{{sym}}}$ (deg)")
            figure_legend(fig, ax)
            paths += save_figure(
                fig, out_dir, stem(prefix, "fig07_error"), formats=formats, dpi=dpi
            )

        # ---- Fig 8: both elevons
        if "fig08_elevons" in want:
            fig, ax = new_figure(2, 1, figsize=(7.0, 5.6))
            for row, (surf, name) in enumerate(
                (("delta_e", "left elevon"), ("delta_a", "right elevon"))
            ):
                a = ax[row, 0]
                plot_controllers(a, res, keys, surf, RAD2DEG)
                a.set_title(f"{name} ${CHANNEL_SYMBOL[surf]}$")
                _finish(a, f"${CHANNEL_SYMBOL[surf]}$ (deg)", xlabel=row == 1)
            fig.suptitle(figure_title("Fig. 8  Elevon deflections", title, res))
            figure_legend(fig, ax)
            paths += save_figure(
                fig, out_dir, stem(prefix, "fig08_elevons"), formats=formats, dpi=dpi
            )

        # ---- Fig 9: virtual error(s)
        ppc_keys = [k for k in keys if f"eps_{channel}" in res[k].variables]
        if ppc_keys and "fig09_virtual_error" in want:
            fig, ax = new_figure(figsize=(7.0, 4.0))
            a = ax[0, 0]
            plot_controllers(a, res, ppc_keys, f"eps_{channel}")
            a.axhline(0.0, color="0.5", lw=0.6)
            fig.suptitle(
                figure_title(rf"Fig. 9  Virtual error $\varepsilon_{{{sym}}}$", title, res)
            )
            _finish(a, rf"$\varepsilon_{{{sym}}}$ (-)")
            figure_legend(fig, ax)
            paths += save_figure(
                fig, out_dir, stem(prefix, "fig09_virtual_error"), formats=formats, dpi=dpi
            )
    return paths


# =========================================================================== Figs 10-11
_SHOCK_FIG_NUMBER = {"ppc": 10, "nppc": 11}


def _amp_label(amp: float, unit: str) -> str:
    return f"shock {format_amplitude(amp)} {unit}".strip()


def plot_shock_study(
    results: Mapping[str, Mapping[float, Any]],
    out_dir: str | Path,
    prefix: str = "shock",
    title: str | None = None,
    *,
    channel: str = "alpha",
    layout: str = "panels",
    shock_time: float | None = None,
    amplitude_unit: str = "N m",
    fig_numbers: Mapping[str, int] | None = None,
    formats: Sequence[str] = DEFAULT_FORMATS,
    dpi: int = DEFAULT_DPI,
) -> list[Path]:
    """Figs 10-11: errors with their own bounds under each shock amplitude, per controller.

    Parameters
    ----------
    results : mapping controller -> (mapping shock amplitude -> Dataset)
        E.g. ``{"ppc": {1e5: ds, 5e5: ds}, "nppc": {...}}``.  One figure per controller.
    out_dir, prefix, title, formats, dpi
        As in :func:`plot_step_family`.  Files: ``<prefix>_fig10_ppc.<fmt>``,
        ``<prefix>_fig11_nppc.<fmt>`` (figure numbers from ``fig_numbers``, default
        ``{"ppc": 10, "nppc": 11}``; other controllers ``<prefix>_<name>``).
    channel : str
        Channel whose error is shown (``alpha``).
    layout : {"panels", "overlay"}
        One panel per amplitude (bounds dashed black, resets dotted red) or one axes
        with a colour per amplitude (bounds dashed in the same colour, resets dotted).
    shock_time : float, optional
        Draws a vertical line at the shock time (paper: 6 s).
    amplitude_unit : str
        Unit shown after the amplitude in the labels.

    Returns
    -------
    list of Path
        Written files.
    """
    if layout not in ("panels", "overlay"):
        raise ValueError(f"layout must be 'panels' or 'overlay', got {layout!r}")
    numbers = dict(_SHOCK_FIG_NUMBER if fig_numbers is None else fig_numbers)
    sym = CHANNEL_SYMBOL.get(channel, channel)
    paths: list[Path] = []
    with rc_style():
        for ctrl, by_amp in results.items():
            runs = {float(a): as_dataset(d) for a, d in sorted(by_amp.items())}
            if not runs:
                continue
            label = controller_style(ctrl)["label"]
            num = numbers.get(ctrl)
            head = f"Fig. {num}  " if num is not None else ""
            name = f"fig{num:02d}_{ctrl}" if num is not None else ctrl
            ttl = figure_title(f"{head}{label}: $e_{{{sym}}}$ under torque shocks", title, runs)
            if layout == "panels":
                n = len(runs)
                fig, ax = new_figure(n, 1, figsize=(7.0, 1.9 * n + 1.2))
                for row, (amp, ds) in enumerate(runs.items()):
                    a = ax[row, 0]
                    s = series(ds, f"e_{channel}")
                    if s is not None:
                        plot_line(
                            a,
                            s[0],
                            RAD2DEG * s[1],
                            {"color": "#1f77b4", "linewidth": 1.3, "label": f"$e_{{{sym}}}$"},
                            termination=termination(ds),
                            label_termination=False,
                        )
                    draw_bounds(a, ds, channel)
                    mark_resets(a, reset_times(ds, channel), "#d62728", "PCR reset")
                    if shock_time is not None:
                        a.axvline(
                            shock_time, color="0.4", lw=0.8, linestyle="-.", label="shock onset"
                        )
                    a.set_title(_amp_label(amp, amplitude_unit) + termination_note(ds))
                    _finish(a, f"$e_{{{sym}}}$ (deg)", xlabel=row == n - 1)
            else:
                fig, ax = new_figure(figsize=(7.0, 4.6))
                a = ax[0, 0]
                for i, (amp, ds) in enumerate(runs.items()):
                    color = f"C{i % 10}"
                    s = series(ds, f"e_{channel}")
                    if s is not None:
                        plot_line(
                            a,
                            s[0],
                            RAD2DEG * s[1],
                            {
                                "color": color,
                                "linewidth": 1.3,
                                "label": _amp_label(amp, amplitude_unit),
                            },
                            termination=termination(ds),
                        )
                    draw_bounds(a, ds, channel, color=color, label=None, fill=False)
                    mark_resets(a, reset_times(ds, channel), color, None)
                if shock_time is not None:
                    a.axvline(shock_time, color="0.4", lw=0.8, linestyle="-.", label="shock onset")
                a.plot(
                    [], [], color="k", linestyle="--", lw=1.0, label=r"bounds $\rho_L$, $\rho_U$"
                )
                a.plot([], [], color="k", linestyle=":", lw=1.0, label="PCR reset")
                _finish(a, f"$e_{{{sym}}}$ (deg)")
            fig.suptitle(ttl)
            figure_legend(fig, ax)
            paths += save_figure(fig, out_dir, stem(prefix, name), formats=formats, dpi=dpi)
    return paths

"""Shared plotting style: controller colours, labels, titles, figure creation and saving.

matplotlib is imported inside the functions only, so importing this module (or
``ghvppc``) never loads it.  Figures are plain :class:`matplotlib.figure.Figure`
objects rendered by the Agg canvas (PNG) and the PDF backend; they are never
registered with ``pyplot``, so no global backend is switched and no window opens.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ghvppc.results.io import atomic_path

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "CHANNEL_SYMBOL",
    "DEFAULT_DPI",
    "DEFAULT_FORMATS",
    "RAD2DEG",
    "controller_style",
    "format_amplitude",
    "figure_legend",
    "figure_title",
    "min_span",
    "new_figure",
    "plot_line",
    "rc_style",
    "release",
    "save_figure",
    "save_png",
    "stem",
    "write_figure",
]

RAD2DEG = 180.0 / math.pi
DEFAULT_DPI = 150
DEFAULT_FORMATS: tuple[str, ...] = ("png", "pdf")

#: matplotlib mathtext symbols of the channels and surfaces
CHANNEL_SYMBOL: dict[str, str] = {
    "alpha": r"\alpha",
    "beta": r"\beta",
    "mu": r"\mu",
    "delta_e": r"\delta_e",
    "delta_a": r"\delta_a",
    "delta_r": r"\delta_r",
}

_FALLBACK_COLORS = ("#ff7f0e", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f")

_RC: dict[str, Any] = {
    "font.size": 10,
    "axes.titlesize": 10,
    "figure.titlesize": 11,
    "axes.labelsize": 10,
    "legend.fontsize": 8.5,
    "xtick.labelsize": 9,
    "ytick.labelsize": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "legend.framealpha": 0.85,
    "figure.constrained_layout.use": True,
    "pdf.fonttype": 42,
    "path.simplify": True,
    "svg.hashsalt": "ghvppc",  # reproducible SVG element ids
}


@contextmanager
def rc_style() -> Iterator[None]:
    """Context with the package's rcParams (restored on exit)."""
    import matplotlib

    rc: Any = _RC
    with matplotlib.rc_context(rc):
        yield


def controller_style(name: str, index: int = 0) -> dict[str, Any]:
    """Line properties (``label``, ``color``, ``linestyle``, ``linewidth``) of a controller.

    Each controller declares its own (``style`` in its module,
    :func:`ghvppc.control.registry.style_of`); a controller that declares none gets a
    fallback colour and its own name as label.

    Parameters
    ----------
    name : str
        Controller name (a built-in's, or a loaded third-party controller's).
    index : int
        Position of the controller in its figure, used to pick a fallback colour.
    """
    from ghvppc.control.registry import style_of

    declared = style_of(name.lower())
    if declared:
        return {"label": name, "linestyle": "-", "linewidth": 1.3,
                "color": _FALLBACK_COLORS[index % len(_FALLBACK_COLORS)], **declared}  # fmt: skip
    return {
        "label": name,
        "color": _FALLBACK_COLORS[index % len(_FALLBACK_COLORS)],
        "linestyle": "-",
        "linewidth": 1.3,
    }


def figure_title(
    base: str, title: str | None, datasets: Sequence[Any] | Mapping[Any, Any] = ()
) -> str:
    """Figure title naming the scenario and the aero variant.

    The run part is ``"<scenario>, aero: <aero_variant>"`` from the first dataset that
    has a ``scenario`` and/or ``aero_variant`` attribute (as set by the scenario
    runner).  With ``title`` the result is ``"<base>\n<title> (<run part>)"``, pieces
    of the run part already in ``title`` left out; without it ``"<base>\n<run part>"``.
    A short result stays on one line (``" - "`` instead of the line break); a long
    second line is wrapped at 80 characters.
    """
    vals = list(datasets.values()) if isinstance(datasets, Mapping) else list(datasets)
    parts: list[str] = []
    for ds in vals:
        attrs = getattr(ds, "attrs", {})
        scen = attrs.get("scenario") or attrs.get("scenario_name")
        aero = attrs.get("aero_variant") or attrs.get("aero")
        if scen:
            parts.append(str(scen))
        if aero:
            parts.append(f"aero: {aero}")
        if parts:
            break
    if title:
        extra = [p for p in parts if p.removeprefix("aero: ") not in title]
        rest = f"{title} ({', '.join(extra)})" if extra else title
    else:
        rest = ", ".join(parts)
    if not rest:
        return base
    if len(base) + len(rest) <= 70:
        return f"{base} - {rest}"
    return base + "\n" + textwrap.fill(rest, width=80)


def new_figure(
    nrows: int = 1,
    ncols: int = 1,
    *,
    figsize: tuple[float, float] | None = None,
    sharex: bool = True,
) -> tuple[Figure, NDArray[Any]]:
    """A pyplot-free figure and its axes as a 2-D object array ``(nrows, ncols)``."""
    from matplotlib.figure import Figure

    if figsize is None:
        figsize = (7.0 * ncols, 2.6 * nrows + 1.2)
    fig = Figure(figsize=figsize)
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False)
    return fig, axes


def stem(prefix: str, name: str) -> str:
    """File stem ``"<prefix>_<name>"`` (just ``name`` without prefix)."""
    return f"{prefix}_{name}" if prefix else name


def save_figure(
    fig: Figure,
    out_dir: str | Path,
    name: str,
    *,
    formats: Sequence[str] = DEFAULT_FORMATS,
    dpi: int = DEFAULT_DPI,
) -> list[Path]:
    """Write ``fig`` as ``out_dir/name.<fmt>`` for each format, atomically, then release it.

    Each file is rendered to a temporary file in ``out_dir`` and moved onto its name
    with :func:`os.replace` (:func:`ghvppc.results.io.atomic_path`).  PDF and SVG output
    have no creation date (and SVG fixed element ids), so identical figures give
    identical files.

    Returns
    -------
    list of Path
        The written files, in the order of ``formats``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    try:
        for fmt in formats:
            fmt = fmt.lower().lstrip(".")
            paths.append(write_figure(fig, out / f"{name}.{fmt}", dpi=dpi))
    finally:
        release(fig)
    return paths


def _metadata(fmt: str) -> dict[str, Any] | None:
    """Metadata with no date or version stamp (PNG, PDF, SVG): identical figures, identical files.

    ``None`` (the backend's own) for the other formats, whose metadata keys differ.
    """
    if fmt == "pdf":
        return {"CreationDate": None, "Creator": "ghvppc", "Producer": None}
    if fmt == "svg":
        return {"Date": None, "Creator": "ghvppc"}
    if fmt == "png":
        return {"Software": None}
    return None


def write_figure(fig: Figure, path: str | Path, *, dpi: int, fmt: str | None = None) -> Path:
    """Write ``fig`` as the file ``path`` in format ``fmt``, atomically.

    ``fmt`` defaults to the suffix of ``path`` (PNG without one).
    Every figure file of the package is written here: rendered to a temporary file next
    to ``path`` and moved onto it (:func:`ghvppc.results.io.atomic_path`), with no date
    or version in its metadata; a PNG by :func:`save_png` (the same pixels as
    ``savefig``'s, in less time).  The figure is left as it is (:func:`save_figure`
    releases it).

    Returns
    -------
    Path
        ``path``.
    """
    target = Path(path)
    fmt = (fmt or target.suffix.lstrip(".") or "png").lower()
    meta = _metadata(fmt)
    with atomic_path(target) as tmp:
        if fmt == "png":
            save_png(fig, tmp, dpi=dpi, metadata=meta or {})
        else:
            fig.savefig(tmp, format=fmt, dpi=dpi, metadata=meta)
    return target


def release(fig: Figure) -> None:
    """Empty ``fig`` (as :meth:`~matplotlib.figure.Figure.clear`), without resetting its axes.

    ``Figure.clear`` first resets every axes (``Axes.clear`` builds new axis, tick and
    spine artists: about 5 % of drawing a figure) only to remove it; here each axes is
    removed as it is, and the garbage collector frees it with its artists.
    """
    for ax in tuple(fig.axes):
        fig.delaxes(ax)
    fig.clear()


def save_png(fig: Figure, path: str | Path, *, dpi: int, metadata: dict[str, Any]) -> None:
    """The PNG of ``fig.savefig(path, format="png", dpi=dpi, metadata=metadata)``, faster.

    The same pixels, by a faster route (tested: both files decoded by Pillow are equal):

    * With a layout engine, :meth:`~matplotlib.figure.Figure.savefig` draws the figure
      twice: once with drawing disabled, only to run the layout engine inside
      :meth:`~matplotlib.figure.Figure.draw`, then for real with the engine turned
      off.  Here the engine runs directly, with the renderer and dpi that ``savefig``
      would give it, and ``savefig`` sees no engine: without the first traversal of
      every artist (about 10 % of a figure's time).
    * ``savefig`` renders the raw RGBA pixels (``format="rgba"``), and
      :func:`ghvppc.plotting.png.encode_png` writes the PNG: unfiltered rows at zlib
      level 3 instead of Pillow's per-row filter search at level 6 (3.5x less CPU for
      the encoding, files about 13 % larger).  Metadata that Pillow would store as
      ``iTXt`` (not Latin-1) is left to ``savefig``.
    """
    import io

    from matplotlib import cbook
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from ghvppc.plotting.png import encode_png, text_chunks_ok

    if not text_chunks_ok(metadata):
        fig.savefig(path, format="png", dpi=dpi, metadata=metadata)
        return
    engine = fig.get_layout_engine()
    original = fig.canvas
    canvas = FigureCanvasAgg(fig)  # what savefig switches to for a PNG
    sink = io.BytesIO()
    try:
        if engine is not None and fig.axes:
            with (
                cbook._setattr_cm(fig, dpi=dpi),
                cbook._setattr_cm(canvas, _device_pixel_ratio=1),
                cbook._setattr_cm(canvas, _is_saving=True),
            ):
                engine.execute(fig)
            # savefig skips its layout draw only when the figure has no engine at all
            # (``set_layout_engine("none")`` leaves a placeholder engine)
            fig._layout_engine = None  # type: ignore[attr-defined]
        try:
            fig.savefig(sink, format="rgba", dpi=dpi)
        finally:
            fig._layout_engine = engine  # type: ignore[attr-defined]
        shape = np.asarray(canvas.renderer.buffer_rgba()).shape  # (height, width, 4)
        rgba = np.frombuffer(sink.getbuffer(), dtype=np.uint8).reshape(shape)
        data = encode_png(rgba, dpi, metadata)
    finally:
        fig.set_canvas(original)
    with open(path, "wb") as fh:
        fh.write(data)


def figure_legend(fig: Figure, axes: Any, *, max_cols: int = 4) -> None:
    """One legend for the whole figure, below the axes (entries de-duplicated by label)."""
    handles: list[Any] = []
    labels: list[str] = []
    for ax in np.ravel(axes):
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab and not lab.startswith("_") and lab not in labels:
                handles.append(h)
                labels.append(lab)
    if not handles:
        return
    # as many columns as fit the figure's width: a wider legend is clipped at both edges
    width = fig.bbox.width * LEGEND_MAX_WIDTH
    for ncol in range(min(len(handles), max_cols), 0, -1):
        leg = fig.legend(handles, labels, loc="outside lower center", ncol=ncol, frameon=False)
        if ncol == 1 or leg.get_window_extent().width <= width:
            return
        leg.remove()


#: a figure legend may use this fraction of the figure's width
LEGEND_MAX_WIDTH = 0.98
#: smallest y half-span of a deflection panel, deg (a surface that does not move shows
#: as flat at 0, not as 1e-14 deg of round-off at full scale)
MIN_HALF_SPAN_DEG = 1.0


def min_span(ax: Axes, half_span: float = MIN_HALF_SPAN_DEG) -> None:
    """Widen the y range of ``ax`` to at least ``[-half_span, half_span]`` around its centre.

    Data are never clipped: the range only grows.  Used where round-off-sized signals
    (a surface or channel that the run does not excite) would otherwise fill the panel.
    """
    lo, hi = ax.get_ylim()
    if hi - lo >= 2.0 * half_span:
        return
    mid = 0.5 * (lo + hi)
    if abs(mid) < half_span:
        mid = 0.0
    ax.set_ylim(mid - half_span, mid + half_span)


def format_amplitude(value: float) -> str:
    """Compact number for labels: ``5e+05`` becomes ``5x10^5`` (mathtext)."""
    txt = f"{value:.3g}"
    if "e" not in txt:
        return txt
    mant, exp = txt.split("e")
    power = rf"10^{{{int(exp)}}}"
    return rf"${power}$" if mant == "1" else rf"${mant}\times{power}$"


def plot_line(
    ax: Axes,
    t: NDArray[np.float64],
    y: NDArray[np.float64],
    style: Mapping[str, Any],
    *,
    termination: str | None = None,
    label_termination: bool = True,
    **extra: Any,
) -> None:
    """Plot one series (NaN gaps allowed); mark an early termination with an ``x``.

    When ``termination`` is given and is not ``"completed"``, the last finite point
    gets an ``x`` marker and (if ``label_termination``) the legend label says how and
    when the run ended.
    """
    kw = {**style, **extra}
    ok = np.isfinite(y) & np.isfinite(t)
    if termination and termination != "completed" and np.any(ok):
        i = int(np.flatnonzero(ok)[-1])
        if label_termination:
            kw["label"] = f"{kw.get('label', '')} [{termination} at {t[i]:.2f} s]"
        ax.plot(t, y, **kw)
        ax.plot([t[i]], [y[i]], marker="x", markersize=7, color=kw.get("color"), linestyle="")
    else:
        ax.plot(t, y, **kw)

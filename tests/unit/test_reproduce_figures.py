"""Figures of a reproduction: split into tasks, drawn in the runs' pool, PNG unless asked.

The speed work on ``ghvppc reproduce`` (issue #9) must not change what the figures
show: the tasks of :func:`ghvppc.reproduce.figures.figure_tasks`, drawn from
:class:`~ghvppc.reproduce.figures.SavedRun` (h5py, only the drawn series), write
byte-identical files to one call of the plotting functions on the xarray datasets.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

import ghvppc.plotting as plotting
from ghvppc.cli.main import main
from ghvppc.reproduce.figures import (
    FORMATS,
    SavedRun,
    check_formats,
    draw_scenario_figures,
    figure_tasks,
)
from ghvppc.reproduce.jobs import NOMINAL, open_dataset, plan
from ghvppc.reproduce.runner import reproduce, run_jobs, run_jobs_and_figures
from ghvppc.scenarios.loader import load_scenario


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> tuple[list, list, Path]:
    """Short step, shock and reentry runs (one terminates early) saved under a folder."""
    root = tmp_path_factory.mktemp("runs")
    scs = [
        load_scenario("paper-pitch-step", {"duration": 1.0, "controllers": ["nppc", "pid"]}),
        load_scenario("paper-pitch-shock", {"duration": 6.5, "shock.amplitudes": [5e6, 2e7]}),
        load_scenario("faithful-reentry", {"duration": 1.0, "controllers": ["nppc", "pid"]}),
    ]
    jobs = plan(scs)
    run_jobs(jobs, root, workers=1)
    return scs, jobs, root


def test_saved_run_reads_what_xarray_reads(saved: tuple[list, list, Path]) -> None:
    _scs, jobs, root = saved
    for job in jobs:
        path = root / job.reldir / "timeseries.nc"
        ref, lazy = open_dataset(path), SavedRun(path)
        assert lazy.variables == set(ref.variables)
        assert lazy.attrs.keys() == ref.attrs.keys()
        for k, v in ref.attrs.items():
            assert type(lazy.attrs[k]) is type(v) and np.array_equal(lazy.attrs[k], v), k
        for name in ref.variables:
            a, b = lazy[name].values, ref[name].values
            assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True), name
    with pytest.raises(KeyError):
        SavedRun(root / jobs[0].reldir / "timeseries.nc")["no_such_series"]


def _one_call(sc, jobs, root: Path, out: Path) -> list[Path]:
    """The figures as one call of the plotting package on xarray datasets (the old path)."""
    mine = [j for j in jobs if j.scenario == sc.name]

    def ds(j):
        return open_dataset(root / j.reldir / "timeseries.nc")

    kw = {"prefix": sc.name, "title": sc.description, "formats": ("png",)}
    if sc.shock is not None:
        sweeps: dict = {}
        for j in mine:
            sweeps.setdefault(j.controller, {})[j.sweep_value] = ds(j)
        return plotting.plot_shock_study(sweeps, out, shock_time=sc.shock.t0, **kw)
    if sc.kind == "reentry":
        runs = {j.controller: ds(j) for j in mine if not j.variant}
        nominal = next(ds(j) for j in mine if j.variant == NOMINAL)
        return plotting.plot_reentry(runs, nominal, out, **kw,
                                     amplitude_limit=sc.plant.actuators.limit)  # fmt: skip
    return plotting.plot_step_family({j.controller: ds(j) for j in mine}, out, **kw)


def test_tasks_write_the_same_files_as_one_call(
    saved: tuple[list, list, Path], tmp_path: Path
) -> None:
    """Split tasks + lazily read series give byte-identical PNGs, in the same order."""
    scs, jobs, root = saved
    for sc in scs:
        old = _one_call(sc, jobs, root, tmp_path / "old" / sc.name)
        new = draw_scenario_figures(sc, jobs, root, tmp_path / "new")
        assert [p.name for p in new] == [p.name for p in old], sc.name
        for a, b in zip(old, new, strict=True):
            assert a.read_bytes() == b.read_bytes(), b.name


def test_figure_tasks_cover_each_figure_once(saved: tuple[list, list, Path]) -> None:
    scs, jobs, root = saved
    step, shock, reentry = (figure_tasks(sc, jobs, root, root / "f") for sc in scs)
    assert [t.only for t in step] == [(n,) for n in plotting.figures.STEP_FIGURES]
    assert sorted(t.runs[0][0] for t in shock) == ["nppc", "ppc"] and len(shock[0].runs) == 2
    assert [t.only for t in reentry] == [(n,) for n in plotting.reentry.REENTRY_FIGURES]
    assert {r[2] for r in reentry[0].runs} == {"", NOMINAL}
    assert all(t.formats == FORMATS == ("png",) for t in step + shock + reentry)


def test_only_rejects_an_unknown_figure(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="only: unknown figure 'fig99'"):
        plotting.plot_step_family({}, tmp_path, only=["fig99"])


def test_check_formats() -> None:
    assert check_formats(["PNG", "pdf", "png", ".svg"]) == ("png", "pdf", "svg")
    with pytest.raises(ValueError, match="^x: unknown figure format 'gif'; allowed: png, pdf"):
        check_formats(["png", "gif"], name="x")
    with pytest.raises(ValueError, match="give one or more"):
        check_formats([])


def test_pool_of_runs_and_figures_matches_serial(
    saved: tuple[list, list, Path], tmp_path: Path
) -> None:
    """Two workers (figures queued behind the runs) give the same outcomes and files."""
    scs, jobs, _root = saved
    scs, jobs = scs[:2], [j for j in jobs if j.scenario != scs[2].name]
    out = {}
    for workers in (1, 2):
        root = tmp_path / str(workers)
        seen: list[str] = []
        outcomes, files = run_jobs_and_figures(
            jobs, root, scs, root / "figures", workers=workers,
            after_runs=lambda done, seen=seen: seen.append(f"{len(done)} runs"),
        )  # fmt: skip
        assert seen == [f"{len(jobs)} runs"]
        out[workers] = (outcomes, files, root)
    (o1, f1, r1), (o2, f2, r2) = out[1], out[2]
    assert [(o.label, o.metrics) for o in o1] == [(o.label, o.metrics) for o in o2]
    assert [p.relative_to(r1) for p in f1] == [p.relative_to(r2) for p in f2]
    assert all(a.read_bytes() == b.read_bytes() for a, b in zip(f1, f2, strict=True))


def test_reproduce_writes_pdf_and_svg_on_request(tmp_path: Path) -> None:
    sc = load_scenario("paper-pitch-step", {"duration": 0.5, "controllers": ["pid"]})
    summary = reproduce(tmp_path / "o", [sc], workers=1, figure_formats=["svg", "png", "pdf"])
    names = [f.name for f in summary.figures]
    stem = "paper-pitch-step_fig06_response"
    assert names[:3] == [f"{stem}.svg", f"{stem}.png", f"{stem}.pdf"]
    assert {f.suffix for f in summary.figures} == {".png", ".pdf", ".svg"}
    assert (tmp_path / "o" / summary.figures[2]).read_bytes().startswith(b"%PDF")
    again = reproduce(tmp_path / "p", [sc], workers=2, figure_formats=["svg", "png", "pdf"])
    assert again.figures == summary.figures and len(again.figures) == 9  # no Fig 9 (no PPC)
    for f in again.figures:  # no date, fixed ids: the same figure gives the same file
        assert (tmp_path / "o" / f).read_bytes() == (tmp_path / "p" / f).read_bytes(), f


def test_cli_figure_formats(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o"
    base = ["run", "paper-pitch-step", "-c", "pid", "--set", "duration=0.5", "-j", "1",
            "--out", str(out)]  # fmt: skip
    assert main([*base, "--figure-formats", "png,gif"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--figure-formats" in err and "'gif'" in err
    assert not out.exists()
    assert main([*base, "--figure-formats", "pdf", "--figure-formats", "png"]) == 0
    figs = sorted(p.name for p in (out / "paper-pitch-step" / "figures").rglob("*.*"))
    assert "paper-pitch-step_fig07_error.pdf" in figs and "paper-pitch-step_fig07_error.png" in figs
    assert main(["reproduce", "-h"]) == 0
    assert "--figure-formats" in capsys.readouterr().out


def _pixels(path: Path) -> tuple[Any, Any, str]:
    """Decoded pixels, resolution and mode of an image file (Pillow)."""
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im), im.info.get("dpi"), im.mode


def test_save_png_writes_what_savefig_writes(tmp_path: Path) -> None:
    """One layout run instead of savefig's extra draw, own encoder: the same PNG pixels.

    A figure like the package's (constrained layout, shared x, mathtext, a figure legend
    placed outside, a suptitle, NaN gaps, a marker), saved with
    ``fig.savefig(format="png")`` and with :func:`ghvppc.plotting.style.save_png`: both
    files decode (Pillow) to the same RGBA pixels and resolution.  Then the PDF saved
    after each (which runs its own layout) is byte-identical, and so is the figure's
    layout engine afterwards.
    """
    pytest.importorskip("matplotlib")
    from ghvppc.plotting.style import figure_legend, new_figure, rc_style, save_png

    t = np.linspace(0.0, 10.0, 20001)
    y = np.sin(3.0 * t) * np.exp(-0.1 * t)
    y[5000:5100] = np.nan

    def draw() -> Any:
        fig, ax = new_figure(2, 1, figsize=(7.0, 5.6))
        for row in range(2):
            a = ax[row, 0]
            a.plot(t, (row + 1) * y, label=r"$e_\alpha$ [diverged at 9.99 s]", lw=1.3)
            a.plot([t[-1]], [y[-1]], marker="x", linestyle="")
            a.set_title(rf"panel {row} $\delta_e$")
            a.set_ylabel(r"$\varepsilon_\alpha$ (-)")
        ax[1, 0].set_xlabel("time (s)")
        fig.suptitle("Fig. 8  Elevon deflections - a long title that needs room")
        figure_legend(fig, ax)
        return fig

    meta = {"Software": None}
    pdf_meta = {"CreationDate": None, "Creator": "ghvppc", "Producer": None}
    with rc_style():
        ref = draw()
        ref.savefig(tmp_path / "ref.png", format="png", dpi=150, metadata=meta)
        ref.savefig(tmp_path / "ref.pdf", format="pdf", dpi=150, metadata=pdf_meta)
        mine = draw()
        engine = mine.get_layout_engine()
        save_png(mine, tmp_path / "mine.png", dpi=150, metadata=meta)
        assert mine.get_layout_engine() is engine
        mine.savefig(tmp_path / "mine.pdf", format="pdf", dpi=150, metadata=pdf_meta)
    a, dpi_a, mode_a = _pixels(tmp_path / "mine.png")
    b, dpi_b, mode_b = _pixels(tmp_path / "ref.png")
    assert (mode_a, a.shape, dpi_a) == (mode_b, b.shape, dpi_b) == ("RGBA", (840, 1050, 4), dpi_b)
    assert np.array_equal(a, b)
    assert (tmp_path / "mine.pdf").read_bytes() == (tmp_path / "ref.pdf").read_bytes()


def test_encode_png_round_trip(tmp_path: Path) -> None:
    """:func:`ghvppc.plotting.png.encode_png`: Pillow reads back every pixel, dpi, text.

    Random RGBA bytes (every value, every channel, transparent pixels too), an odd size,
    Latin-1 text; non-Latin-1 text is refused by ``text_chunks_ok`` (Pillow would write
    it as iTXt: ``save_png`` then leaves the file to Pillow).
    """
    from PIL import Image

    from ghvppc.plotting.png import encode_png, text_chunks_ok

    rng = np.random.default_rng(9)
    img = rng.integers(0, 256, size=(37, 53, 4), dtype=np.uint8)
    meta = {"Software": None, "Title": "caf\u00e9 plot", "Author": "ghvppc"}
    assert text_chunks_ok(meta)
    (tmp_path / "a.png").write_bytes(encode_png(img, 150, meta))
    with Image.open(tmp_path / "a.png") as im:
        im.load()
        assert im.mode == "RGBA" and im.size == (53, 37)
        assert np.array_equal(np.asarray(im), img)
        assert im.text == {"Title": "caf\u00e9 plot", "Author": "ghvppc"}
        ref = tmp_path / "b.png"
        Image.fromarray(img).save(ref, dpi=(150, 150))
    with Image.open(ref) as im_ref:
        assert im.info["dpi"] == im_ref.info["dpi"]
    assert not text_chunks_ok({"Title": "\u03b1 step"})
    with pytest.raises(ValueError, match="uint8"):
        encode_png(img.astype(np.float64), 150)


def test_write_figure_is_savefig_atomic_and_reproducible(tmp_path: Path) -> None:
    """:func:`ghvppc.plotting.style.write_figure`, the one writer of every figure file.

    A campaign-like figure (box plots and step histograms, titles with ``y`` given):
    the PNG decodes to ``savefig``'s pixels; a second write gives the same bytes; the
    format is the suffix's (PNG without one) unless ``fmt`` says; a PDF carries no date
    and no producer version; a failing write leaves the old file and no temporary.
    """
    pytest.importorskip("matplotlib")
    from matplotlib.figure import Figure

    from ghvppc.plotting.style import write_figure

    rng = np.random.default_rng(3)
    fig = Figure(figsize=(6.4, 4.0))
    axes = fig.subplots(2, 2, squeeze=False)
    for k in range(2):
        data = [rng.normal(size=200), rng.normal(1.0, 2.0, size=200)]
        axes[0, k].boxplot(data, whis=(5, 95), showfliers=False)
        axes[0, k].set_title(f"metric {k} [deg]", fontsize=9, y=1.0)
        for d in data:
            axes[1, k].hist(d, bins=30, histtype="step")
    fig.savefig(tmp_path / "ref.png", format="png", dpi=110, metadata={"Software": None})
    assert write_figure(fig, tmp_path / "a.png", dpi=110) == tmp_path / "a.png"
    a, dpi_a, mode_a = _pixels(tmp_path / "a.png")
    b, dpi_b, mode_b = _pixels(tmp_path / "ref.png")
    assert (mode_a, a.shape, dpi_a) == (mode_b, b.shape, dpi_b)
    assert np.array_equal(a, b)
    write_figure(fig, tmp_path / "again.png", dpi=110)
    assert (tmp_path / "again.png").read_bytes() == (tmp_path / "a.png").read_bytes()
    png = b"\x89PNG\r\n\x1a\n"
    write_figure(fig, tmp_path / "bare", dpi=110)
    write_figure(fig, tmp_path / "named.dat", dpi=110, fmt="png")
    assert (tmp_path / "bare").read_bytes()[:8] == (tmp_path / "named.dat").read_bytes()[:8] == png
    write_figure(fig, tmp_path / "a.pdf", dpi=110)
    pdf = (tmp_path / "a.pdf").read_bytes()
    # no date to differ by (a date has one-second steps: comparing two writes could pass)
    assert pdf.startswith(b"%PDF") and b"/CreationDate" not in pdf and b"/Producer" not in pdf
    with pytest.raises(ValueError):
        write_figure(fig, tmp_path / "a.png", dpi=110, fmt="no-such-format")
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "again.png").read_bytes()
    assert not list(tmp_path.glob(".*.tmp"))

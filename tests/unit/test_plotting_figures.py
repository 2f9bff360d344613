"""Plotting: every figure function writes non-empty PNG/PDF files from synthetic runs."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from ghvppc.plotting import plot_reentry, plot_shock_study, plot_step_family

CH = ("alpha", "beta", "mu")
SURF = ("delta_e", "delta_a", "delta_r")
D2R = math.pi / 180.0


def synthetic_run(
    *,
    t_final: float = 10.0,
    dt: float = 0.01,
    ppc: bool = True,
    step: tuple[str, float, float] | None = ("alpha", 2.0, 5.0 * D2R),
    zeta: float = 0.6,
    wn: float = 4.0,
    shock: tuple[float, float] | None = None,
    reentry: bool = False,
    terminate_at: float | None = None,
    termination: str = "nonfinite_state",
    scenario: str = "synthetic",
) -> xr.Dataset:
    """Dataset shaped like ``SimulationResult.to_xarray()`` with smooth synthetic signals.

    ``step`` = (channel, time, amplitude rad) gives a second-order response;
    ``shock`` = (time, amplitude rad) adds a decaying error kick on alpha;
    ``reentry`` gives slowly varying commands on all channels and a descending path;
    ``terminate_at`` truncates the run and appends a NaN sample (failed run).
    """
    t = np.arange(0.0, t_final + dt / 2, dt)
    n = t.size
    cmd = {ch: np.zeros(n) for ch in CH}
    act = {ch: np.zeros(n) for ch in CH}
    if reentry:
        cmd["alpha"] = D2R * (2.0 + 1.5 * np.tanh((t - 20.0) / 5.0))
        cmd["beta"] = D2R * 0.2 * np.sin(2 * np.pi * t / 50.0)
        cmd["mu"] = D2R * 5.0 * np.tanh((t - 40.0) / 8.0)
        for k, ch in enumerate(CH):
            act[ch] = cmd[ch] + D2R * 0.1 * np.exp(-t / 3.0) * np.cos(1.3 * t + k)
            act[ch] += D2R * 0.02 * np.sin(0.7 * t + k)
    if step is not None:
        ch, ts, amp = step
        s = np.maximum(t - ts, 0.0)
        wd = wn * math.sqrt(1 - zeta**2)
        z = 1 - np.exp(-zeta * wn * s) / math.sqrt(1 - zeta**2) * np.sin(wd * s + math.acos(zeta))
        cmd[ch] = np.where(t >= ts, amp * (1 - np.exp(-s / 0.3)), 0.0)
        act[ch] = np.where(t >= ts, amp * z, 0.0)
    if shock is not None:
        t_sh, a_sh = shock
        s = np.maximum(t - t_sh, 0.0)
        act["alpha"] = act["alpha"] + np.where(t >= t_sh, a_sh * s * np.exp(1 - s / 0.3) / 0.3, 0)
    data: dict[str, tuple[str, np.ndarray]] = {}
    h = 33000.0 - 80.0 * t
    data.update(
        V=("time", 4590.0 - 2.0 * t),
        gamma=("time", np.full(n, -0.02)),
        chi=("time", np.zeros(n)),
        h=("time", h),
        x=("time", 4590.0 * t),
        y=("time", 10.0 * t**2 / max(t_final, 1.0)),
        p=("time", np.zeros(n)),
        q=("time", np.gradient(act["alpha"], t)),
        r=("time", np.zeros(n)),
        mach=("time", np.full(n, 15.0)),
        qbar=("time", np.full(n, 5e4)),
        aero_validity_flags=("time", np.zeros(n, dtype=np.int8)),
    )
    for k, ch in enumerate(CH):
        e = act[ch] - cmd[ch]
        data[ch] = ("time", act[ch])
        data[f"{ch}_cmd"] = ("time", cmd[ch])
        data[f"{ch}_cmd_dot"] = ("time", np.gradient(cmd[ch], t))
        data[f"e_{ch}"] = ("time", e)
        if ppc:
            e0 = max(abs(e).max(), 0.2 * D2R)
            rho = (2 * e0 - 0.05 * D2R) * np.exp(-1.5 * t) + 0.05 * D2R
            reset = np.zeros(n)
            if shock is not None and ch == "alpha" and shock[1] > 1.0 * D2R:
                i = int(np.searchsorted(t, shock[0] + 0.2))
                reset[i] = 1.0
                rho = rho + np.where(t >= t[i], 2 * e.max() * np.exp(-1.5 * (t - t[i])), 0.0)
            data[f"rho_lower_{ch}"] = ("time", -rho)
            data[f"rho_upper_{ch}"] = ("time", rho)
            ratio = np.clip(e / rho, -0.99, 0.99)
            data[f"eps_{ch}"] = ("time", 0.5 * np.log((1 + ratio) / (1 - ratio)))
            data[f"pcr_reset_{ch}"] = ("time", reset)
            data[f"outside_{ch}"] = ("time", np.zeros(n))
        data[SURF[k]] = ("time", np.clip(-3.0 * act[ch] + 0.01 * k, -20 * D2R, 20 * D2R))
        data[f"{SURF[k]}_cmd"] = data[SURF[k]]
    ds = xr.Dataset(
        data,
        coords={"time": ("time", t)},
        attrs={
            "termination_reason": "completed",
            "termination_time": float(t[-1]),
            "dt": dt,
            "scenario": scenario,
            "aero_variant": "nominal",
        },
    )
    if terminate_at is not None:
        ds = ds.sel(time=slice(None, terminate_at))
        tail = ds.isel(time=[-1]).copy(deep=True)
        tail = tail.assign_coords(time=tail.time + dt)
        for v in tail.data_vars:
            if tail[v].dtype.kind == "f":
                tail[v][:] = np.nan
        ds = xr.concat([ds, tail], dim="time")
        ds.attrs.update(termination_reason=termination, termination_time=float(ds.time[-1]))
    return ds


def _check_files(paths: list[Path], n_expected: int) -> None:
    assert len(paths) == n_expected
    for p in paths:
        assert p.exists() and p.stat().st_size > 1000, p
        head = p.read_bytes()[:8]
        if p.suffix == ".png":
            assert head == b"\x89PNG\r\n\x1a\n"
        else:
            assert p.suffix == ".pdf" and head.startswith(b"%PDF")
    # no temporary files left behind
    assert not [q for q in paths[0].parent.iterdir() if q.name.endswith(".tmp")]


def test_step_family(tmp_path: Path) -> None:
    res = {
        "nppc": synthetic_run(zeta=0.9),
        "dsmc": synthetic_run(ppc=False, zeta=0.7, wn=2.5),
        "pid": synthetic_run(ppc=False, zeta=0.4),
    }
    paths = plot_step_family(res, tmp_path, prefix="step", title="pitch step 5 deg")
    _check_files(paths, 8)
    names = {p.name for p in paths}
    assert "step_fig06_response.png" in names and "step_fig09_virtual_error.pdf" in names


def test_step_family_without_ppc_and_early_termination(tmp_path: Path) -> None:
    res = {
        "dsmc": synthetic_run(ppc=False),
        "pid": synthetic_run(ppc=False, zeta=0.1, terminate_at=4.0, termination="diverged"),
    }
    paths = plot_step_family(res, tmp_path, prefix="", formats=("png",))
    _check_files(paths, 3)  # no Fig 9 without virtual errors
    assert {p.name for p in paths} == {
        "fig06_response.png",
        "fig07_error.png",
        "fig08_elevons.png",
    }


@pytest.mark.parametrize("layout", ["panels", "overlay"])
def test_shock_study(tmp_path: Path, layout: str) -> None:
    amps = (0.5 * D2R, 2.0 * D2R, 4.0 * D2R)
    res = {
        "ppc": {
            a: synthetic_run(
                shock=(6.0, a), terminate_at=7.0 if a > 3 * D2R else None, scenario="shock"
            )
            for a in amps
        },
        "nppc": {a: synthetic_run(shock=(6.0, a), scenario="shock") for a in amps},
    }
    paths = plot_shock_study(res, tmp_path, layout=layout, shock_time=6.0)
    _check_files(paths, 4)
    assert {p.stem for p in paths} == {"shock_fig10_ppc", "shock_fig11_nppc"}
    with pytest.raises(ValueError):
        plot_shock_study(res, tmp_path, layout="grid")


def test_reentry(tmp_path: Path) -> None:
    kw = {"t_final": 100.0, "dt": 0.1, "step": None, "reentry": True, "scenario": "reentry"}
    res = {
        "nppc": synthetic_run(**kw),
        "dsmc": synthetic_run(ppc=False, **kw),
        "pid": synthetic_run(ppc=False, terminate_at=60.0, **kw),
    }
    nominal = synthetic_run(ppc=True, **kw)
    paths = plot_reentry(res, nominal, tmp_path)
    _check_files(paths, 14)
    assert "reentry_fig15_error_mu.pdf" in {p.name for p in paths}
    # without a nominal run and without any PPC run: no Fig 16, still no crash
    only = {"pid": res["pid"]}
    paths2 = plot_reentry(only, None, tmp_path / "b", formats=("png",))
    _check_files(paths2, 6)


def test_import_ghvppc_does_not_import_matplotlib() -> None:
    code = (
        "import sys, ghvppc, ghvppc.plotting, ghvppc.metrics;"
        "bad = [m for m in sys.modules if m.split('.')[0] == 'matplotlib'];"
        "sys.exit(1 if bad else 0)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_no_pyplot_figures_left_open(tmp_path: Path) -> None:
    # a user's session with pyplot loaded and a figure of their own open (a notebook):
    # the plotting functions must neither leave figures in pyplot's registry nor change
    # the current figure.  Headless, pyplot resolves its default backend to Agg.
    import matplotlib.pyplot as plt

    mine = plt.figure()
    try:
        before = plt.get_fignums()
        paths = plot_step_family({"nppc": synthetic_run()}, tmp_path, formats=("png",))
        _check_files(paths, 4)
        assert plt.get_fignums() == before
        assert plt.gcf() is mine
    finally:
        plt.close(mine)


def test_accepts_simulation_result(tmp_path: Path) -> None:
    from ghvppc.control.diagnostics import N_DIAG
    from ghvppc.results.result import SimulationResult

    n = 201
    t = np.linspace(0.0, 2.0, n)
    x = np.zeros((n, 18))
    x[:, 6] = 0.05 * (1 - np.exp(-t))
    res = SimulationResult(
        t=t, x=x, cmd=np.full((n, 3), 0.0), cmd_dot=np.zeros((n, 3)), u=np.zeros((n, 3)),
        diag=np.zeros((n, N_DIAG)), flags=np.zeros(n, dtype=np.int64), mach=np.full(n, 15.0),
        qbar=np.full(n, 5e4), termination="completed", termination_time=2.0, dt=0.01,
        is_ppc=True,
    )  # fmt: skip
    paths = plot_step_family({"nppc": res, "pid": synthetic_run(ppc=False)}, tmp_path)
    _check_files(paths, 8)
    paths = plot_reentry({"nppc": res}, res, tmp_path / "r", formats=("pdf",))
    _check_files(paths, 7)

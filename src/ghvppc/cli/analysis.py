"""``ghvppc modes``, ``ghvppc loops`` and ``ghvppc feasibility`` (wire with :func:`register`).

Linear analysis at a trim point (python-control) and the feasibility map of the
paper's reentry.  Importing this module is cheap (typer and rich only); the
numerics load when a command runs.  Bad input raises click's ``UsageError``
(one line on stderr, exit code 2, nothing written).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Annotated, NoReturn

import typer
from rich.console import Console
from rich.table import Table

from ghvppc._clicompat import click_exceptions, folder_path, split_names

__all__ = ["feasibility_command", "loops_command", "modes_command", "register"]


def _console() -> Console:
    """Rich console for stdout; when piped, wide enough that the tables are not cut."""
    return Console() if sys.stdout.isatty() else Console(width=140)


def register(app: typer.Typer) -> None:
    """Add the ``modes``, ``loops`` and ``feasibility`` commands to ``app``."""
    app.command("modes")(modes_command)
    app.command("loops")(loops_command)
    app.command("feasibility")(feasibility_command)


def _fail(message: str) -> NoReturn:
    """Bad input: a click ``UsageError`` (one line on stderr, exit code 2)."""
    raise click_exceptions().UsageError(message)


def _finite(name: str, value: float, lo: float, hi: float, unit: str) -> float:
    if not (math.isfinite(value) and lo <= value <= hi):
        _fail(f"{name} must be in [{lo:g}, {hi:g}] {unit}, got {value}")
    return value


def _variant(value: str) -> str:
    if value not in ("faithful", "paper"):
        from ghvppc._validation import closest

        hint = closest(value, ["faithful", "paper"])
        _fail(f"--aero-variant must be faithful or paper, got {value!r}{hint}")
    return value


def _flight(velocity: float, altitude: float, alpha_deg: float, beta_deg: float, mu_deg: float):
    _finite("--velocity", velocity, 1.0, 20000.0, "m/s")
    _finite("--altitude", altitude, -5000.0, 86000.0, "m")
    _finite("--alpha-deg", alpha_deg, -89.0, 89.0, "deg")
    _finite("--beta-deg", beta_deg, -89.0, 89.0, "deg")
    _finite("--mu-deg", mu_deg, -180.0, 180.0, "deg")
    return velocity, altitude, math.radians(alpha_deg), math.radians(beta_deg), math.radians(mu_deg)


def _fmt_s(v: float | None) -> str:
    return "-" if v is None else f"{v:.3g}"


Velocity = Annotated[float, typer.Option("--velocity", help="airspeed, m/s")]
Altitude = Annotated[float, typer.Option("--altitude", help="geometric altitude, m")]
AlphaDeg = Annotated[float, typer.Option("--alpha-deg", help="angle of attack, deg")]
BetaDeg = Annotated[float, typer.Option("--beta-deg", help="sideslip, deg")]
MuDeg = Annotated[float, typer.Option("--mu-deg", help="bank angle, deg")]
Variant = Annotated[str, typer.Option("--aero-variant", help="faithful | paper")]
AsJson = Annotated[bool, typer.Option("--json", help="print JSON instead of a table")]


def modes_command(
    velocity: Velocity = 4590.0,
    altitude: Altitude = 33000.0,
    alpha_deg: AlphaDeg = 0.0,
    beta_deg: BetaDeg = 0.0,
    mu_deg: MuDeg = 0.0,
    aero_variant: Variant = "faithful",
    states: Annotated[
        str,
        typer.Option("--states", help="comma list of rigid-body states (default: 9-state model)"),
    ] = "",
    as_json: AsJson = False,
) -> None:
    """Open-loop modes at a moment trim: eigenvalues, names, damping, frequency, time to double."""
    v, h, a, b, m = _flight(velocity, altitude, alpha_deg, beta_deg, mu_deg)
    _variant(aero_variant)
    from ghvppc.vehicle.linearize import RIGID_STATES, linearize
    from ghvppc.vehicle.modes import modes

    names = [s.strip() for s in states.split(",") if s.strip()] or list(RIGID_STATES)
    try:
        sys_ = linearize(v, h, a, beta=b, mu=m, aero_variant=aero_variant, states=names)
    except ValueError as exc:
        _fail(str(exc).splitlines()[0])
    ms = modes(sys_)
    if as_json:
        doc = {"trim": sys_.trim.as_dict(), "states": names, "modes": [x.as_dict() for x in ms]}
        typer.echo(json.dumps(doc, indent=2))
        return
    tp = sys_.trim
    de, da, dr = (math.degrees(d) for d in tp.deflections)
    table = Table(
        title=(
            f"Open-loop modes, {tp.aero_variant} aero, V = {v:g} m/s, h = {h:g} m, "
            f"alpha = {alpha_deg:g} deg"
        ),
        caption=(
            f"Mach {tp.mach:.2f}; trim delta_e = {de:.3f}, delta_a = {da:.3f}, "
            f"delta_r = {dr:.3f} deg; participation factors >= 0.1"
        ),
    )
    table.add_column("mode", no_wrap=True)
    for col in ("eigenvalue (1/s)", "damping", "w_n (rad/s)", "t_double (s)", "t_half (s)"):
        table.add_column(col, justify="right")
    table.add_column("main states")
    for x in ms:
        lam = x.eigenvalue
        ev = f"{lam.real:+.4f}" + (f"±{lam.imag:.4f}j" if x.oscillatory else "")
        top = sorted(x.participation.items(), key=lambda kv: -kv[1])
        main = " ".join(f"{k}:{p:.2f}" for k, p in top if p >= 0.1)
        damp = "-" if math.isnan(x.damping) else f"{x.damping:+.3f}"
        table.add_row(x.name, ev, damp, f"{x.natural_frequency:.4f}",
                      _fmt_s(x.time_to_double), _fmt_s(x.time_to_half), main)  # fmt: skip
    _console().print(table)


def _limits(text: str) -> list[float]:
    """Comma list of numbers and ``start:stop:step`` ranges (stop included)."""
    out: list[float] = []
    try:
        for item in (x.strip() for x in text.split(",")):
            if not item:
                continue
            if ":" in item:
                a, b, st = (float(x) for x in item.split(":"))
                if not (st > 0 and b >= a and (b - a) / st <= 200):
                    raise ValueError
                n = int(math.floor((b - a) / st + 1e-9)) + 1
                out += [round(a + k * st, 10) for k in range(n)]
            else:
                out.append(float(item))
    except ValueError:
        _fail(f"--limits-deg must be numbers and start:stop:step ranges, got {text!r}")
    return sorted(set(out))


def feasibility_command(
    out: Annotated[
        Path,
        typer.Option(
            "--out",
            help="folder for feasibility.{json,csv,md,png}",
            parser=folder_path,
            metavar="<path>",
        ),
    ] = Path("feasibility-paper-reentry"),
    controllers: Annotated[
        list[str] | None,
        typer.Option(
            "-c",
            "--controllers",
            "--controller",
            help="controllers, comma-separated or repeated (default: nppc,ppc,dsmc,pid)",
        ),
    ] = None,  # fmt: skip
    limits_deg: Annotated[
        str,
        typer.Option(
            "--limits-deg",
            help="surface limits of the rows, deg: numbers and a:b:step, comma-separated",
        ),
    ] = "20:24:0.5,25:35:1",
    tol_percent: Annotated[
        float, typer.Option("--tol-percent", help="bisection stop, % of the boundary value")
    ] = 1.0,
    scenario: Annotated[
        str, typer.Option("--scenario", help="scenario with eq. (28) perturbations")
    ] = "paper-reentry",
) -> None:
    """Feasibility map: largest eq. (28) amplitude per surface limit and controller (bisection)."""
    names = split_names(controllers) or (
        [] if controllers is not None else ["nppc", "ppc", "dsmc", "pid"]
    )
    lims = _limits(limits_deg)
    if not (math.isfinite(tol_percent) and 0.01 <= tol_percent <= 50.0):
        _fail(f"--tol-percent must be in [0.01, 50] %, got {tol_percent}")
    from ghvppc.campaign.feasibility import (
        FeasibilityError,
        feasibility_map,
        validate_request,
        write_map,
    )

    try:
        validate_request(names, lims, tol_percent / 100.0, scenario)
    except FeasibilityError as exc:
        _fail(str(exc))
    from ghvppc.results.staging import OutputError, check_output_dir

    try:
        check_output_dir(out)  # before any work; nothing is made until the map is written
    except OutputError as exc:
        _fail(str(exc))
    con = _console()

    def progress(done: int, total: int, label: str) -> None:
        con.print(f"[{done}/{total}] {label}", highlight=False)

    fmap = feasibility_map(names, lims, scenario=scenario, tol=tol_percent / 100.0,
                           progress=progress)  # fmt: skip
    paths = write_map(fmap, out)
    con.print(fmap.markdown(), highlight=False, markup=False)
    for p in paths:
        con.print(f"wrote {p}", highlight=False)


def loops_command(
    scenario: Annotated[
        str, typer.Argument(help="scenario whose trim point and gains are used")
    ] = "paper-pitch-step",
    controllers: Annotated[
        list[str] | None,
        typer.Option(
            "-c",
            "--controllers",
            "--controller",
            help="linear built-ins pid, lqr: comma-separated or repeated (default: both)",
        ),
    ] = None,  # fmt: skip
    figure: Annotated[
        Path | None, typer.Option("--figure", help="write a Bode/Nichols figure (PNG/PDF/SVG)")
    ] = None,
    as_json: AsJson = False,
) -> None:
    """Loops of PID/LQR at the scenario's trim point: gain, phase, delay margins per surface."""
    names = split_names(controllers) if controllers is not None else ["pid", "lqr"]
    bad = [c for c in names or [] if c not in ("pid", "lqr")]
    if bad or not names:
        given = ",".join(controllers or [])
        _fail(f"--controllers: linear built-ins are pid and lqr, got {given!r}")
    if figure is not None:
        if figure.suffix.lower() not in (".png", ".pdf", ".svg"):
            _fail(f"--figure must end in .png, .pdf or .svg, got {figure.name!r}")
        from ghvppc.results.staging import OutputError, check_output_file

        try:
            check_output_file(figure, "--figure")  # before the analysis, not after it
        except OutputError as exc:
            _fail(str(exc))
    from ghvppc.scenarios.controllers import ControllerError
    from ghvppc.scenarios.linear import loop_analysis
    from ghvppc.scenarios.loader import ScenarioError

    try:
        analyses = [loop_analysis(scenario, c) for c in names]
    except (ScenarioError, ControllerError, ValueError) as exc:
        _fail(str(exc).splitlines()[0])
    if figure is not None:
        from ghvppc.plotting.linear import loop_figure

        loop_figure(analyses, figure)
    if as_json:
        typer.echo(json.dumps([a.as_dict() for a in analyses], indent=2))
        return
    for an in analyses:
        table = Table(title=f"{an.controller} on {an.scenario}: loops broken at the actuator input")
        for col in ("loop", "upper GM (dB)", "lower GM (dB)", "phase margin (deg)",
                    "crossover (rad/s)", "delay margin (ms)"):  # fmt: skip
            table.add_column(col, justify="left" if col == "loop" else "right")
        for lp in an.loops:
            table.add_row(lp.name, _db(lp.gain_margin), _db(lp.gain_margin_lower),
                          _num(lp.phase_margin_deg), _num(lp.phase_crossover_freq),
                          _num(1e3 * lp.delay_margin))  # fmt: skip
        con = _console()
        con.print(table)
        slow = [m for m in an.closed_loop_modes() if m.eigenvalue.real > 0]
        text = ", ".join(f"{m.name} {m.eigenvalue.real:+.4f} 1/s" for m in slow) or "none"
        con.print(f"closed-loop poles with Re > 0: {text}", highlight=False)


def _num(v: float | None) -> str:
    return "inf" if v is None or not math.isfinite(v) else f"{v:.4g}"


def _db(v: float | None) -> str:
    if v is None or not math.isfinite(v):
        return "inf"
    if v <= 0:
        return "-inf"
    return f"{20 * math.log10(v):+.2f}"

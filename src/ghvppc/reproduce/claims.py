"""The claims of the paper's §4, each evaluated from the computed metrics by a fixed rule.

Every claim is a :class:`Claim` row: the claim in one line, the paper's figure,
the rule (written before looking at the numbers, and printed in the report),
the measured numbers and the verdict (``holds`` / ``does not hold`` /
``not evaluated`` when a run the rule needs is missing).  The thresholds are
module constants, the same for both aero variants; nothing is tuned to agree.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ghvppc.reproduce.jobs import NOMINAL, Outcome
from ghvppc.scenarios.config import Scenario, sweep_label

__all__ = [
    "Claim",
    "evaluate_claims",
    "HOLDS",
    "FAILS",
    "MISSING",
    "READINGS",
    "READING_ANGLE",
    "READING_ERROR",
]

HOLDS = "holds"
FAILS = "does not hold"
MISSING = "not evaluated"

#: "does not overshoot": overshoot at most this, % of the step
NO_OVERSHOOT_PCT = 1.0
#: "overshoots more": PID's overshoot exceeds NPPC's by more than this, percentage points
MORE_OVERSHOOT_PP = 0.5
#: "similar speed": NPPC's 10-90 % rise time at most this factor times the fastest baseline's
SIMILAR_RISE_FACTOR = 1.5
#: "converges more slowly / faster": the slower 2 % settling time exceeds the faster one by
#: more than this factor. Without a margin a 0.2 ms difference (1/25 of a sample) decided a
#: verdict; 10 % is the settling-time analogue of MORE_OVERSHOOT_PP, a difference a reader
#: of Fig 6/7 can see (0.1 s on a 1 s settling time, 20 samples at dt = 5 ms)
SLOWER_FACTOR = 1.1
#: "similar accuracy": |steady-state error| at most this fraction of the step (or the baselines')
SIMILAR_SS_FRACTION = 0.01
#: "bounded" virtual error: |eps| below this (kappa within 4.5e-5 of 0 and 1)
EPS_BOUND = 10.0
#: more PCR resets than this in a channel means the bounds were kept only by resetting
#: again and again (each abrupt event of these scenarios -- a step, a shock -- costs 1-3)
MAX_RESETS = 5
#: "convergent" virtual error: tail mean |eps| at most this fraction of its post-step maximum
EPS_CONVERGED_FRACTION = 0.5
#: "near 0" virtual error at the end of the reentry: tail mean |eps| at most this
EPS_NEAR_ZERO = 1.0
#: "realisable": fraction of the run at the amplitude limit / at the rate limit at most this
SATURATION_FRACTION = 0.05
#: "re-converges" after a shock: |steady-state error| at most this fraction of the step
RECONVERGED_FRACTION = 0.05
#: reentry trajectory "about 8 km and 1 km": tolerances, m
PAPER_DROP_M, DROP_TOL_M = 8000.0, 2000.0
PAPER_LATERAL_M, LATERAL_TOL_M = 1000.0, 500.0

CHANNELS = ("alpha", "beta", "mu")
SURFACES = ("delta_e", "delta_a", "delta_r")


#: the two readings of a comparative step claim the paper makes "from the two figures"
#: (Fig. 6 plots alpha, Fig. 7 the control error): label, figure, quantity judged
READING_ANGLE = "Fig 6: alpha"
READING_ERROR = "Fig 7: error"
READINGS: dict[str, tuple[str, str]] = {
    READING_ANGLE: ("Fig 6", "alpha vs its final command (X.overshoot_pct, X.settling_time)"),
    READING_ERROR: (
        "Fig 7",
        "e = alpha - prefiltered command (X.err_overshoot_pct, X.err_settling_time)",
    ),
}


@dataclass(frozen=True)
class Claim:
    """One evaluated claim.

    ``reading`` is empty for a claim with one reading; a claim whose text is ambiguous
    between two figures is evaluated once per reading (:data:`READINGS`), each row with
    its own ``quantity`` (the metric judged), rule and verdict.
    """

    scenario: str
    family: str
    claim: str
    figure: str
    rule: str
    measured: str
    verdict: str
    reading: str = ""
    quantity: str = ""


Key = tuple[str, str, float | None, str]


class _Runs:
    def __init__(self, outcomes: Sequence[Outcome]) -> None:
        self.by_key: dict[Key, Outcome] = {
            (o.scenario, o.controller, o.sweep_value, o.variant): o for o in outcomes
        }

    def get(
        self, sc: str, ctrl: str, sweep: float | None = None, variant: str = ""
    ) -> Outcome | None:
        return self.by_key.get((sc, ctrl, sweep, variant))


def _m(o: Outcome | None, key: str) -> Any:
    return None if o is None else o.metrics.get(key)


def _ok(o: Outcome | None) -> bool:
    return o is not None and o.termination == "completed"


def _f(v: Any, fmt: str = ".3g", unit: str = "") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:{fmt}}{unit}"


def _deg(v: Any) -> str:
    return "n/a" if v is None else f"{math.degrees(float(v)):.3g} deg"


def _term(o: Outcome | None) -> str:
    if o is None:
        return "missing"
    if o.termination == "completed":
        return "completed"
    return f"{o.termination} at {o.termination_time:.2f} s"


def _verdict(cond: bool | None) -> str:
    if cond is None:
        return MISSING
    return HOLDS if cond else FAILS


def _inf(v: Any) -> float:
    return math.inf if v is None else float(v)


# ------------------------------------------------------------------------------ step
def _step_claims(sc: Scenario, runs: _Runs) -> list[Claim]:
    steps = sc.commands.steps()
    ch = steps[0][0] if steps else "alpha"
    amp_deg = abs(steps[0][2]) if steps else 0.0
    n, p, d = (runs.get(sc.name, c) for c in ("nppc", "pid", "dsmc"))
    out: list[Claim] = []

    def add(claim: str, fig: str, rule: str, measured: str, cond: bool | None) -> None:
        out.append(Claim(sc.name, sc.family, claim, fig, rule, measured, _verdict(cond)))

    def add2(claim: str, reading: str, rule: str, measured: str, cond: bool | None) -> None:
        fig, quantity = READINGS[reading]
        out.append(
            Claim(sc.name, sc.family, claim, fig, rule, measured, _verdict(cond), reading, quantity)
        )

    # "From the two figures [6 and 7] ... the overshoot of PID is larger, and the error
    # convergence of DSMC is slower ... NPPC ... non-overshooting and faster convergence":
    # each of these is judged on alpha (Fig 6) and on the control error (Fig 7).
    for reading, os_key, ts_key, what in (
        (READING_ANGLE, "overshoot_pct", "settling_time", "alpha overshoot beyond the final "
         "command, % of the step"),
        (READING_ERROR, "err_overshoot_pct", "err_settling_time", "overshoot of the error "
         "past the prefiltered command, % of the step"),
    ):  # fmt: skip
        os_n, os_p = _m(n, f"{ch}.{os_key}"), _m(p, f"{ch}.{os_key}")
        add2(
            "NPPC does not overshoot",
            reading,
            f"NPPC run completes and its {what} <= {NO_OVERSHOOT_PCT:g} %",
            f"NPPC {_f(os_n, '.2f', ' %')} ({_term(n)})",
            None if n is None else (_ok(n) and os_n is not None and os_n <= NO_OVERSHOOT_PCT),
        )
        add2(
            "PID overshoots more than NPPC",
            reading,
            f"{what}: PID's > NPPC's + {MORE_OVERSHOOT_PP:g} percentage points, both runs "
            "complete",
            f"PID {_f(os_p, '.2f', ' %')}, NPPC {_f(os_n, '.2f', ' %')}",
            None
            if n is None or p is None
            else (
                _ok(n) and _ok(p) and os_n is not None and os_p is not None
                and os_p > os_n + MORE_OVERSHOOT_PP
            ),
        )  # fmt: skip
        band = "|alpha - final command|" if reading == READING_ANGLE else "|e|"
        ts = {c: _m(runs.get(sc.name, c), f"{ch}.{ts_key}") for c in ("nppc", "dsmc", "pid")}
        ts_n, ts_d = ts["nppc"], ts["dsmc"]
        itae = {c: _m(runs.get(sc.name, c), f"{ch}.err_itae") for c in ("nppc", "dsmc", "pid")}
        itae_txt = (
            "; error ITAE " + ", ".join(f"{c.upper()} {_f(v, '.3g', ' s^2')}" for c, v in
                                        itae.items())
            if reading == READING_ERROR else ""
        )  # fmt: skip
        add2(
            "DSMC converges more slowly than NPPC",
            reading,
            f"2 % settling time of {band} (from the raw step) of DSMC > {SLOWER_FACTOR:g} x "
            "NPPC's; NPPC must "
            "complete and settle (a run that never settles counts as infinitely slow)",
            f"DSMC {_f(ts_d, '.2f', ' s')}, NPPC {_f(ts_n, '.2f', ' s')}{itae_txt}",
            None
            if n is None or d is None
            else (ts_n is not None and _inf(ts_d) > SLOWER_FACTOR * ts_n and _ok(n)),
        )
        base = [c for c in ("pid", "dsmc") if runs.get(sc.name, c) is not None]
        add2(
            "NPPC converges faster than PID and DSMC",
            reading,
            f"2 % settling time of {band} (from the raw step) of every baseline > "
            f"{SLOWER_FACTOR:g} x NPPC's; NPPC "
            "must complete and settle (a baseline that never settles counts as infinitely slow)",
            ", ".join(f"{c.upper()} {_f(ts[c], '.2f', ' s')}" for c in ("nppc", "pid", "dsmc")),
            None
            if n is None or not base
            else (
                _ok(n) and ts_n is not None
                and all(_inf(ts[c]) > SLOWER_FACTOR * ts_n for c in base)
            ),
        )  # fmt: skip
    # the two readings of each claim side by side (claim order, then Fig 6, Fig 7)
    order = list(dict.fromkeys(c.claim for c in out))
    out.sort(key=lambda c: (order.index(c.claim), list(READINGS).index(c.reading)))
    rises = {c: _m(runs.get(sc.name, c), f"{ch}.rise_time") for c in ("nppc", "pid", "dsmc")}
    sss = {c: _m(runs.get(sc.name, c), f"{ch}.ss_error") for c in ("nppc", "pid", "dsmc")}
    base_rise = [v for c, v in rises.items() if c != "nppc" and v is not None]
    base_ss = [abs(v) for c, v in sss.items() if c != "nppc" and v is not None]
    cond: bool | None = None
    if n is not None and (p is not None or d is not None):
        ss_lim = max([math.radians(SIMILAR_SS_FRACTION * amp_deg), *base_ss])
        cond = (
            _ok(n)
            and rises["nppc"] is not None
            and bool(base_rise)
            and rises["nppc"] <= SIMILAR_RISE_FACTOR * min(base_rise)
            and sss["nppc"] is not None
            and abs(sss["nppc"]) <= ss_lim
        )
    add(
        "NPPC has similar response speed and accuracy to PID and DSMC",
        "Figs 6-7",
        f"rise time (10-90 %) of NPPC <= {SIMILAR_RISE_FACTOR:g} x the fastest baseline's, and "
        f"|steady-state error| of NPPC <= max({SIMILAR_SS_FRACTION:g} x step, baselines' "
        "|steady-state error|)",
        "rise " + ", ".join(f"{c.upper()} {_f(v, '.3f', ' s')}" for c, v in rises.items())
        + "; ss error " + ", ".join(f"{c.upper()} {_deg(v)}" for c, v in sss.items()),
        cond,
    )  # fmt: skip
    add(*_inside_bounds(n, "Fig 7"))
    eps_max = [_m(n, f"{c}.eps_max_abs") for c in CHANNELS]
    eps_step = _m(n, f"{ch}.eps_max_abs_after_step")
    eps_tail = _m(n, f"{ch}.eps_tail_mean_abs")
    cond = None
    if n is not None:
        finite = [v for v in eps_max if v is not None]
        cond = (
            _ok(n)
            and len(finite) == len(CHANNELS)
            and max(finite) < EPS_BOUND
            and eps_step is not None
            and eps_tail is not None
            and eps_tail <= EPS_CONVERGED_FRACTION * eps_step
        )
    add(
        "NPPC's virtual error is convergent and bounded",
        "Fig 9",
        f"NPPC run completes, max |eps| < {EPS_BOUND:g} in every channel, and in the step "
        f"channel mean |eps| over the last 10 % of the run <= {EPS_CONVERGED_FRACTION:g} x "
        "its maximum after the step",
        f"max |eps_{ch}| {_f(eps_step)} after the step, tail mean {_f(eps_tail)}; "
        f"max |eps| all channels {_f(max([v for v in eps_max if v is not None], default=None))}",
        cond,
    )
    add(*_realisable([runs.get(sc.name, c) for c in ("nppc", "dsmc", "pid")], "Fig 8"))
    return out


def _inside_bounds(n: Outcome | None, fig: str) -> tuple[str, str, str, str, bool | None]:
    outside = [_m(n, f"{c}.time_outside") for c in CHANNELS]
    resets = [_m(n, f"{c}.pcr_resets") for c in CHANNELS]
    cond = None
    if n is not None:
        cond = (
            _ok(n)
            and all(v is not None and v == 0.0 for v in outside)
            and all(v is None or v <= MAX_RESETS for v in resets)
        )
    measured = (
        "time outside "
        + ", ".join(f"{c} {_f(v, '.3g', ' s')}" for c, v in zip(CHANNELS, outside, strict=True))
        + "; PCR resets "
        + ", ".join(f"{c} {_f(v, 'd')}" for c, v in zip(CHANNELS, resets, strict=True))
        + f" ({_term(n)})"
    )
    return (
        "NPPC's errors stay inside the performance bounds throughout",
        fig,
        "NPPC run completes and the error is never at or outside the bounds in force "
        "(time_outside = 0 s in alpha, beta and mu), with at most "
        f"{MAX_RESETS} PCR resets per channel (more means the bounds were kept only by "
        "resetting them again and again)",
        measured,
        cond,
    )


def _realisable(outs: Sequence[Outcome | None], fig: str) -> tuple[str, str, str, str, bool | None]:
    present = [o for o in outs if o is not None]
    parts: list[str] = []
    cond: bool | None = None if not present else True
    for o in present:
        amp = max((_m(o, f"{s}.frac_amp_limit") or 0.0) for s in SURFACES)
        rate = max((_m(o, f"{s}.frac_rate_limit") or 0.0) for s in SURFACES)
        dmax = max((_m(o, f"{s}.max_abs") or 0.0) for s in SURFACES)
        ok = _ok(o) and amp <= SATURATION_FRACTION and rate <= SATURATION_FRACTION
        cond = bool(cond) and ok
        parts.append(
            f"{o.controller.upper()} max |delta| {_deg(dmax)}, at amplitude limit "
            f"{100 * amp:.1f} %, at rate limit {100 * rate:.1f} %"
            + ("" if _ok(o) else f" ({_term(o)})")
        )
    names = "/".join(o.controller.upper() for o in present) or "the controllers"
    return (
        f"Deflections are realisable ({names})",
        fig,
        f"each run completes and no surface is at its amplitude limit or its rate limit for "
        f"more than {100 * SATURATION_FRACTION:g} % of the run",
        "; ".join(parts) or "no runs",
        cond,
    )


# ------------------------------------------------------------------------------ shock
def _lost(o: Outcome | None) -> bool | None:
    """Conventional PPC 'lost': terminated, or the error left its funnel after the shock."""
    if o is None:
        return None
    if not _ok(o):
        return True
    outside = [_m(o, f"post_shock.{c}.time_outside") for c in CHANNELS]
    return any(v is not None and v > 0.0 for v in outside)


def _shock_claims(sc: Scenario, runs: _Runs) -> list[Claim]:
    assert sc.shock is not None
    amps = sorted(sc.shock.amplitudes, key=abs)
    steps = sc.commands.steps()
    ch = steps[0][0] if steps else "alpha"
    amp_deg = abs(steps[0][2]) if steps else 1.0
    out: list[Claim] = []
    ppc = {a: runs.get(sc.name, "ppc", a) for a in amps}
    npc = {a: runs.get(sc.name, "nppc", a) for a in amps}
    lost = {a: _lost(o) for a, o in ppc.items()}

    def mn(a: float) -> str:
        return sweep_label(a).removeprefix("shock_")

    cond: bool | None = None
    if all(v is not None for v in lost.values()):
        cond = lost[amps[0]] is False and lost[amps[-1]] is True
    first_lost = next((a for a in amps if lost[a]), None)
    measured = "; ".join(
        f"{mn(a)}: "
        + ("missing" if o is None else (_term(o) if not _ok(o) else
           f"outside {_f(_m(o, f'post_shock.{ch}.time_outside'), '.3g', ' s')}"))
        for a, o in ppc.items()
    )  # fmt: skip
    out.append(
        Claim(
            sc.name,
            sc.family,
            "Conventional PPC loses stability or its funnel beyond some shock amplitude",
            "Fig 10",
            "PPC is intact at the smallest amplitude (completes, error never outside its funnel "
            "after the shock) and lost at the largest (terminates, or the error leaves its "
            "funnel after the shock); threshold = smallest lost amplitude",
            measured
            + (f"; threshold {mn(first_lost)}" if first_lost is not None else "; no threshold"),
            _verdict(cond),
        )
    )
    tol = math.radians(RECONVERGED_FRACTION * amp_deg)
    cond = None
    if all(o is not None for o in npc.values()):
        cond = all(
            _ok(o) and _m(o, f"{ch}.ss_error") is not None and abs(_m(o, f"{ch}.ss_error")) <= tol
            for o in npc.values()
        )
    out.append(
        Claim(
            sc.name,
            sc.family,
            "NPPC stays stable and re-converges after every shock",
            "Fig 11",
            f"at every amplitude the NPPC run completes and |steady-state error| (last 10 % of "
            f"the run) <= {RECONVERGED_FRACTION:g} x step ({math.degrees(tol):.3g} deg)",
            "; ".join(
                f"{mn(a)}: {_term(o) if not _ok(o) else _deg(_m(o, f'{ch}.ss_error'))}"
                for a, o in npc.items()
            ),
            _verdict(cond),
        )
    )
    lost_amps = [a for a in amps if lost[a]]
    cond = None
    if lost_amps and all(npc[a] is not None for a in lost_amps):
        cond = all(
            _ok(npc[a])
            and (_m(npc[a], f"post_shock.{ch}.pcr_resets") or 0) >= 1
            and _m(npc[a], f"{ch}.ss_error") is not None
            and abs(_m(npc[a], f"{ch}.ss_error")) <= tol
            for a in lost_amps
        )
    elif not lost_amps and all(v is not None for v in lost.values()):
        cond = False
    out.append(
        Claim(
            sc.name,
            sc.family,
            "NPPC recovers by resetting its funnel where conventional PPC fails",
            "Figs 10-11",
            "at every amplitude where PPC is lost, NPPC completes with >= 1 PCR reset after the "
            "shock and re-converges (|steady-state error| <= "
            f"{RECONVERGED_FRACTION:g} x step); no PPC failure in the sweep: does not hold",
            "; ".join(
                f"{mn(a)}: {_f(_m(npc[a], f'post_shock.{ch}.pcr_resets'), 'd')} resets, "
                f"ss error {_deg(_m(npc[a], f'{ch}.ss_error'))} ({_term(npc[a])})"
                for a in lost_amps
            )
            or "PPC never lost",
            _verdict(cond),
        )
    )
    return out


# ------------------------------------------------------------------------------ reentry
def _reentry_claims(sc: Scenario, runs: _Runs) -> list[Claim]:
    n = runs.get(sc.name, "nppc")
    out: list[Claim] = []

    def add(claim: str, fig: str, rule: str, measured: str, cond: bool | None) -> None:
        out.append(Claim(sc.name, sc.family, claim, fig, rule, measured, _verdict(cond)))

    c, f, r, m, v = _inside_bounds(n, "Figs 13-15")
    add(c + " under the reentry uncertainties", f, r, m, v)
    eps_max = [_m(n, f"{ch}.eps_max_abs") for ch in CHANNELS]
    eps_tail = [_m(n, f"{ch}.eps_tail_mean_abs") for ch in CHANNELS]
    cond = None
    if n is not None:
        cond = (
            _ok(n)
            and all(x is not None and x < EPS_BOUND for x in eps_max)
            and all(x is not None and x <= EPS_NEAR_ZERO for x in eps_tail)
        )
    add(
        "NPPC's virtual errors stay bounded and converge near 0",
        "Fig 16",
        f"NPPC run completes, max |eps| < {EPS_BOUND:g} and mean |eps| over the last 10 % of "
        f"the run <= {EPS_NEAR_ZERO:g} in every channel",
        "max |eps| "
        + ", ".join(f"{ch} {_f(x)}" for ch, x in zip(CHANNELS, eps_max, strict=True))
        + "; tail mean "
        + ", ".join(f"{ch} {_f(x)}" for ch, x in zip(CHANNELS, eps_tail, strict=True)),
        cond,
    )
    add(*_realisable([n], "Fig 17"))
    nom = next(
        (o for (s, _c, _w, var), o in runs.by_key.items() if s == sc.name and var == NOMINAL),
        None,
    )
    drop, lat = _m(nom, "traj.altitude_drop_m"), _m(nom, "traj.lateral_m")
    cond = None
    if nom is not None:
        cond = (
            _ok(nom)
            and drop is not None
            and lat is not None
            and abs(drop - PAPER_DROP_M) <= DROP_TOL_M
            and abs(lat - PAPER_LATERAL_M) <= LATERAL_TOL_M
        )
    pert = (
        f"; perturbed NPPC: {_f(_m(n, 'traj.altitude_drop_m'), '.0f', ' m')}, "
        f"{_f(_m(n, 'traj.lateral_m'), '.0f', ' m')}"
        if n is not None
        else ""
    )
    add(
        "The nominal trajectory drops about 8 km and moves about 1 km laterally in 100 s",
        "Fig 12b",
        f"nominal-plant run: altitude drop within {PAPER_DROP_M / 1000:g} +- "
        f"{DROP_TOL_M / 1000:g} km and lateral movement within {PAPER_LATERAL_M / 1000:g} +- "
        f"{LATERAL_TOL_M / 1000:g} km",
        f"nominal ({nom.controller.upper() if nom else 'n/a'}): drop {_f(drop, '.0f', ' m')}, "
        f"lateral {_f(lat, '.0f', ' m')}{pert}",
        cond,
    )
    return out


def evaluate_claims(scenarios: Sequence[Scenario], outcomes: Sequence[Outcome]) -> list[Claim]:
    """Evaluate the §4 claims for every scenario of kind step, shock or reentry."""
    runs = _Runs(outcomes)
    out: list[Claim] = []
    for sc in scenarios:
        if sc.shock is not None:
            out.extend(_shock_claims(sc, runs))
        elif sc.kind == "step":
            out.extend(_step_claims(sc, runs))
        elif sc.kind == "reentry":
            out.extend(_reentry_claims(sc, runs))
    return out


def claims_summary(claims: Sequence[Claim]) -> Mapping[str, int]:
    """Count of claims per verdict."""
    counts = {HOLDS: 0, FAILS: 0, MISSING: 0}
    for c in claims:
        counts[c.verdict] = counts.get(c.verdict, 0) + 1
    return counts

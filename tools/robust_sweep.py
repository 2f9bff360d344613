"""Trade-off of the robust terms Delta_sE, Delta_fE and of the AAC rule after a reset.

For each setting, runs NPPC / PPC / DSMC on

* ``faithful-reentry`` (100 s, uncertain plant): max |e_alpha|, |e_beta|, |e_mu| (deg),
  PCR resets (all channels), surface activity (total variation of the three actual
  deflections, deg) and time at the amplitude limit;
* ``paper-pitch-step`` and ``faithful-pitch-step``: error overshoot against the
  prefiltered command (%), error 2 % settling (s), alpha overshoot (%), resets;
* ``paper-pitch-shock`` at 2e7 N m and ``faithful-pitch-shock`` at 4.5e6 N m: resets,
  max |e_alpha| after the shock (deg), final |ss error| (deg);

and prints Markdown tables (``docs/controllers.md`` section 9.2 is this output).

    python tools/robust_sweep.py [--json out.json] [--part dse|dfe|aac|all]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

CTRLS = ("nppc", "ppc", "dsmc")
DSE = (0.0, 0.0004, 0.0008, 0.0016, 0.003, 0.006)
DFE = (0.1, 0.25, 0.5, 1.0)


def _run(scenario: str, ctrl: str, params: dict[str, Any], sweep: float | None = None) -> Any:
    import ghvppc

    ov = {"controller_params": {ctrl: params}} if params else None
    return ghvppc.simulate(scenario, ctrl, sweep_value=sweep, overrides=ov)


def _deg(v: Any) -> float:
    return math.degrees(v) if v is not None else math.nan


def evaluate(ctrl: str, params: dict[str, Any]) -> dict[str, Any]:
    """All the numbers of one setting."""
    out: dict[str, Any] = {}
    r = _run("faithful-reentry", ctrl, params)
    m = r.metrics()
    out["reentry.term"] = r.termination
    for ch in ("alpha", "beta", "mu"):
        out[f"reentry.max_e_{ch}"] = _deg(m.get(f"{ch}.max_abs"))
    out["reentry.resets"] = sum(int(m.get(f"{c}.pcr_resets") or 0) for c in ("alpha", "beta", "mu"))
    out["reentry.tv"] = _deg(
        sum(m[f"{s}.total_variation"] for s in ("delta_e", "delta_a", "delta_r"))
    )
    out["reentry.sat"] = max(m[f"{s}.frac_amp_limit"] for s in ("delta_e", "delta_a", "delta_r"))
    for sc in ("paper-pitch-step", "faithful-pitch-step"):
        r = _run(sc, ctrl, params)
        m = r.metrics()
        out[f"{sc}.err_os"] = m.get("alpha.err_overshoot_pct")
        out[f"{sc}.err_ts"] = m.get("alpha.err_settling_time")
        out[f"{sc}.os"] = m.get("alpha.overshoot_pct")
        out[f"{sc}.resets"] = m.get("alpha.pcr_resets")
        out[f"{sc}.term"] = r.termination
    for sc, amp in (("paper-pitch-shock", 2.0e7), ("faithful-pitch-shock", 4.5e6)):
        if ctrl == "dsmc":
            continue  # not a controller of the shock study
        r = _run(sc, ctrl, params, amp)
        m = r.metrics(t_window=(6.0, None))
        out[f"{sc}.resets"] = m.get("alpha.pcr_resets")
        out[f"{sc}.max_e"] = _deg(m.get("alpha.max_abs"))
        out[f"{sc}.ss"] = abs(_deg(m.get("alpha.ss_error")))
        out[f"{sc}.term"] = r.termination
    return out


def _f(v: Any, fmt: str) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return format(v, fmt)


def _rows(label: str, ctrl: str, o: dict[str, Any]) -> tuple[str, str]:
    ps, fs = "paper-pitch-step", "faithful-pitch-step"
    track = (
        f"| {ctrl} | {label} | {_f(o['reentry.max_e_alpha'], '.4f')} | "
        f"{_f(o['reentry.max_e_beta'], '.2e')} | {_f(o['reentry.max_e_mu'], '.4f')} | "
        f"{o['reentry.resets']} | {_f(o['reentry.tv'], '.0f')} | "
        f"{_f(100 * o['reentry.sat'], '.1f')} |"
    )
    shock = ""
    if "paper-pitch-shock.resets" in o:
        shock = (
            f"{_f(o['paper-pitch-shock.resets'], 'd')} / "
            f"{_f(o['paper-pitch-shock.ss'], '.1e')} | "
            f"{_f(o['faithful-pitch-shock.resets'], 'd')} / "
            f"{_f(o['faithful-pitch-shock.max_e'], '.3f')} |"
        )
    else:
        shock = "- | - |"
    step = (
        f"| {ctrl} | {label} | {_f(o[ps + '.err_os'], '.2f')} / {_f(o[ps + '.err_ts'], '.2f')}"
        f" / {_f(o[ps + '.os'], '.2f')} / {_f(o[ps + '.resets'], 'd')} | "
        f"{_f(o[fs + '.err_os'], '.2f')} / {_f(o[fs + '.err_ts'], '.2f')} / "
        f"{_f(o[fs + '.os'], '.2f')} / {_f(o[fs + '.resets'], 'd')} | {shock}"
    )
    return track, step


HEAD_TRACK = (
    "| controller | setting | reentry max abs e_alpha (deg) | max abs e_beta (deg) | "
    "max abs e_mu (deg) | resets | surface total variation (deg) | at amplitude limit (%) |\n"
    "|---|---|---|---|---|---|---|---|"
)
HEAD_STEP = (
    "| controller | setting | paper 5 deg step: error overshoot % / error settling s / alpha "
    "overshoot % / resets | faithful 1.8 deg step: same | paper shock 20 MN m: resets / abs ss "
    "error deg | faithful shock 4.5 MN m: resets / max abs e after the shock deg |\n"
    "|---|---|---|---|---|---|"
)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", help="write every number to this file")
    ap.add_argument("--part", default="all", choices=("dse", "dfe", "aac", "all"))
    args = ap.parse_args(argv)
    settings: list[tuple[str, str, str, dict[str, Any]]] = []
    if args.part in ("dse", "all"):
        for c in CTRLS:
            for v in DSE:
                settings.append(("dse", c, f"Delta_sE = {v:g}", {"outer": {"delta_sE": [v] * 3}}))
    if args.part in ("dfe", "all"):
        for c in CTRLS:
            for v in DFE:
                settings.append(
                    ("dfe", c, f"Delta_fE,q = {v:g}", {"inner": {"delta_fE": [v, 0.1, 0.1]}})
                )
    if args.part in ("aac", "all"):
        for rule in ("running_peak", "reset_instant"):
            funnel = {"aac_rule": rule}
            p = {f"funnel_{ch}": funnel for ch in ("alpha", "beta", "mu")}
            settings.append(("aac", "nppc", f"AAC {rule}", p))
    results = []
    for part, ctrl, label, params in settings:
        o = evaluate(ctrl, params)
        results.append({"part": part, "controller": ctrl, "setting": label, **o})
        print(f"done {part} {ctrl} {label}", file=sys.stderr)
    for part in ("dse", "dfe", "aac"):
        rows = [r for r in results if r["part"] == part]
        if not rows:
            continue
        tr, st = zip(*(_rows(r["setting"], r["controller"], r) for r in rows), strict=True)
        print(f"\n### {part}: tracking on faithful-reentry\n\n{HEAD_TRACK}")
        print("\n".join(tr))
        print(f"\n### {part}: steps and shocks\n\n{HEAD_STEP}")
        print("\n".join(st))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(results, fh, indent=1, default=str)
    return 0


if __name__ == "__main__":
    sys.exit(main())

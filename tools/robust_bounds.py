"""Measured sup |Delta_s| and sup |Delta_f| (eq. 18, Assumption 1) per scenario family.

Runs every packaged scenario with each of its controllers (each shock amplitude of a
sweep) and evaluates the lumped deviations of the true plant from the controllers'
nominal model along the recorded run (``ghvppc.control.robust.model_deviations``).
Prints, per scenario and per family, the sup over the completed runs of
``|Delta_s|`` (alpha, beta, mu; rad/s) and ``|Delta_f|`` (q, r, p; rad/s^2), both over
the whole run and with the pulse of a shock scenario (``[t0, t0 + duration]``)
excluded, and the paper's condition ``Delta_sE >= sup |Delta_s|``,
``Delta_fE >= sup |Delta_f|`` for the controllers' current defaults.

A run that stops early (diverged) is listed but left out of the sup: past departure
the "deviation" is that of a state the model was never meant for.

    python tools/robust_bounds.py [--json out.json] [--set outer.delta_sE=...]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import defaultdict
from typing import Any

import numpy as np

CH_S = ("alpha", "beta", "mu")
CH_F = ("q", "r", "p")


def measure(job: Any) -> dict[str, Any]:
    """Run one job; sup |Delta_s|, sup |Delta_f| per channel (whole run and off the pulse)."""
    from ghvppc.control.robust import model_deviations
    from ghvppc.simulate.api import run_spec

    spec = job.spec
    res = run_spec(spec)
    P = spec.plant.pack()
    D = spec.plant.disturbance_table()
    MP = (spec.model_plant or spec.plant.nominal()).pack()
    ds, df = model_deviations(res.t, res.x, res.u, P, D, MP)
    off = np.ones(res.t.shape, dtype=bool)
    shock = job.info.get("shock")
    if shock:
        t0, dur = float(shock["t0"]), float(shock["duration"])
        off &= ~((res.t >= t0) & (res.t <= t0 + dur + spec.dt))

    def sup(a: np.ndarray, m: np.ndarray) -> list[float]:
        return [float(np.nanmax(np.abs(a[m, i]))) for i in range(3)]

    allm = np.ones(res.t.shape, dtype=bool)
    return {
        "scenario": job.scenario,
        "family": job.info["family"],
        "kind": job.info["kind"],
        "controller": job.controller,
        "sweep_value": job.sweep_value,
        "completed": res.termination == "completed",
        "termination": res.termination,
        "ds": sup(ds, allm),
        "df": sup(df, allm),
        "ds_off_pulse": sup(ds, off),
        "df_off_pulse": sup(df, off),
    }


def _fmt(v: list[float]) -> str:
    return " / ".join(f"{x:.3g}" for x in v)


def _table(rows: list[dict[str, Any]], group: str) -> list[str]:
    agg: dict[str, dict[str, np.ndarray]] = defaultdict(dict)
    counts: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for r in rows:
        g = r[group] if group == "scenario" else f"{r['family']}-{r['kind']}"
        counts[g][1] += 1
        if not r["completed"]:
            continue
        counts[g][0] += 1
        for k in ("ds", "df", "ds_off_pulse", "df_off_pulse"):
            cur = agg[g].get(k)
            v = np.asarray(r[k])
            agg[g][k] = v if cur is None else np.maximum(cur, v)
    lines = [
        f"| {group} | runs used | sup abs Delta_s alpha / beta / mu (rad/s) | "
        "sup abs Delta_f q / r / p (rad/s^2) | Delta_f off the shock pulse (rad/s^2) |",
        "|---|---|---|---|---|",
    ]
    for g, a in agg.items():
        used, tot = counts[g]
        lines.append(
            f"| `{g}` | {used} of {tot} | {_fmt(list(a['ds']))} | {_fmt(list(a['df']))} | "
            f"{_fmt(list(a['df_off_pulse']))} |"
        )
    return lines


def _seeds(n: int, names: str | None) -> int:
    """sup |Delta_s|, |Delta_f| over seeds 0..n-1 of every scenario with structural spread."""
    from ghvppc.reproduce.jobs import plan
    from ghvppc.scenarios.registry import load_all

    scs = [s for s in load_all() if s.random_uncertainty.structural_spread > 0.0]
    if names:
        scs = [s for s in scs if s.name in set(names.split(","))]
    for sc in scs:
        ds_max, df_max, used = np.zeros(3), np.zeros(3), 0
        for seed in range(n):
            variant = sc.model_copy(update={"seed": seed})
            for job in plan([variant], {sc.name: sc.controllers[:1]}):
                if job.variant:
                    continue
                r = measure(job)
                if r["completed"]:
                    used += 1
                    ds_max = np.maximum(ds_max, r["ds"])
                    df_max = np.maximum(df_max, r["df"])
        print(
            f"{sc.name} ({sc.controllers[0]}, seeds 0..{n - 1}, {used} completed): sup Delta_s "
            f"{_fmt(list(ds_max))} rad/s, sup Delta_f {_fmt(list(df_max))} rad/s^2"
        )
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", help="also write the per-run numbers to this file")
    ap.add_argument("--scenarios", help="comma list (default: every packaged scenario)")
    ap.add_argument(
        "--seeds",
        type=int,
        default=0,
        help="also run the scenarios with a random structural deviation under seeds "
        "0..N-1 (the dispersion of a campaign) and print the sup over the seeds",
    )
    args = ap.parse_args(argv)
    if args.seeds:
        return _seeds(args.seeds, args.scenarios)

    from ghvppc.control.params import DSMCParams, NPPCParams
    from ghvppc.reproduce.jobs import plan
    from ghvppc.scenarios.registry import load_all

    scs = load_all()
    if args.scenarios:
        keep = set(args.scenarios.split(","))
        scs = [s for s in scs if s.name in keep]
    rows = [measure(j) for j in plan(scs) if not j.variant]
    for r in rows:
        tag = "" if r["completed"] else f"  ({r['termination']}: not used)"
        sv = "" if r["sweep_value"] is None else f"/{r['sweep_value']:g}"
        print(
            f"{r['scenario']}/{r['controller']}{sv}: Delta_s {_fmt(r['ds'])} rad/s, "
            f"Delta_f {_fmt(r['df'])} rad/s^2 (off pulse {_fmt(r['df_off_pulse'])}){tag}"
        )
    print()
    print("\n".join(_table(rows, "scenario")))
    print()
    print("\n".join(_table(rows, "family")))
    n, d = NPPCParams(), DSMCParams()
    ok = [r for r in rows if r["completed"]]
    sup_s = np.max([r["ds"] for r in ok], axis=0)
    sup_f_off = np.max([r["df_off_pulse"] for r in ok], axis=0)
    print()
    for name, p in (("nppc/ppc", n), ("dsmc", d)):
        dse, dfe = np.asarray(p.outer.delta_sE), np.asarray(p.inner.delta_fE)
        print(
            f"{name}: Delta_sE {_fmt(list(dse))} >= sup {_fmt(list(sup_s))}: "
            f"{bool(np.all(dse >= sup_s))}; Delta_fE {_fmt(list(dfe))} >= sup off pulse "
            f"{_fmt(list(sup_f_off))}: {bool(np.all(dfe >= sup_f_off))}"
        )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=1, allow_nan=False, default=lambda v: None)
    return 0 if all(math.isfinite(x) for r in ok for x in r["ds"]) else 1


if __name__ == "__main__":
    sys.exit(main())

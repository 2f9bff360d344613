"""Measure the step metrics of the built-in controllers (table of docs/controllers.md).

For each registry controller with its default parameters, on

* the paper-compatible aero variant: a 5 deg alpha step at t = 2 s;
* the faithful variant: the largest holdable step (1.8 deg, see
  :func:`ghvppc.simulate.evaluation.holdable_step`);

from trim at V0 = 4590 m/s, h0 = 33 km through the 0.3 s prefilter (RK4, 0.005 s,
12 s simulated), it prints overshoot (% of the step) and the 2 % settling time
(measured from the raw step time, :func:`ghvppc.metrics.step.step_metrics`), plus the
saturated time and the number of PCR resets, as a Markdown table.

Usage::

    python tools/step_metrics.py [--json]
"""

from __future__ import annotations

import argparse
import json

from ghvppc.control.diagnostics import G_RESET
from ghvppc.control.registry import names
from ghvppc.simulate.evaluation import StepScenario, holdable_step, run_step, step_response


def measure() -> list[dict[str, object]]:
    """Run every controller on both variants; one row per (controller, variant)."""
    rows: list[dict[str, object]] = []
    cases = [("paper", 5.0), ("faithful", holdable_step("faithful"))]
    for name in names():
        for variant, step in cases:
            sc = StepScenario(variant=variant, step_deg=(step, 0.0, 0.0), t_final=12.0)
            run = run_step(name, sc)
            m = step_response(run, sc)
            total, longest = run.saturation_time(sc.dt)
            rows.append(
                {
                    "controller": name,
                    "variant": variant,
                    "step_deg": step,
                    "termination": run.termination,
                    "overshoot_pct": m["overshoot_pct"],
                    "settling_time_s": m["settling_time"],
                    "rise_time_s": m["rise_time"],
                    "saturated_s": round(total, 3),
                    "longest_saturation_s": round(longest, 3),
                    "pcr_resets": int(run.diag[:, G_RESET].sum()),
                }
            )
    return rows


def _fmt(v: object, nd: int) -> str:
    return "n/a" if v is None else f"{float(v):.{nd}f}"  # type: ignore[arg-type]


def markdown(rows: list[dict[str, object]]) -> str:
    """The rows as a Markdown table."""
    head = (
        "| controller | variant | step (deg) | overshoot (%) | 2 % settling (s) | "
        "rise 10-90 % (s) | saturated (s) | PCR resets |\n"
        "|---|---|---|---|---|---|---|---|"
    )
    lines = [head]
    for r in rows:
        lines.append(
            f"| {r['controller']} | {r['variant']} | {r['step_deg']} | "
            f"{_fmt(r['overshoot_pct'], 2)} | {_fmt(r['settling_time_s'], 3)} | "
            f"{_fmt(r['rise_time_s'], 3)} | {r['saturated_s']} | {r['pcr_resets']} |"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print JSON instead of Markdown")
    args = ap.parse_args()
    rows = measure()
    print(json.dumps(rows, indent=2) if args.json else markdown(rows))


if __name__ == "__main__":
    main()

"""Static pitch-trim demand along the paper-reentry command profile under eq. (28).

A thin printer around :func:`ghvppc.scenarios.trim_demand.trim_demand` (the library
function holds the equations and is tested against a direct trim): at each time the
symmetric elevon deflection that zeroes the pitch moment about the c.g. of the
*perturbed* plant (paper aero variant, V0 = 4590 m/s, h0 = 33 km, p = q = r = 0) at the
commanded alpha.  Where the demand exceeds the amplitude limit no controller can hold
the command.

Usage: ``python tools/reentry_trim_demand.py [SCALE [LIMIT_DEG]]`` (SCALE = fraction of
eq. (28)'s amplitude, default 1; LIMIT_DEG default 20).
"""

from __future__ import annotations

import sys

import numpy as np

from ghvppc.scenarios.trim_demand import trim_demand


def main(argv: list[str]) -> None:
    scale = float(argv[0]) if argv else 1.0
    limit = float(argv[1]) if len(argv) > 1 else 20.0
    d = trim_demand("paper-reentry", scale, times=np.arange(8.0, 20.01, 0.5))
    for k, t in enumerate(d.t):
        d_deg = float(np.rad2deg(d.delta[k]))
        flag = f"  <-- beyond the {limit:g} deg limit" if abs(d_deg) > limit else ""
        print(f"t = {t:5.1f} s  alpha_c = {np.rad2deg(d.alpha_cmd[k]):5.2f} deg  "
              f"D_m = {d.delta_m[k]:+.3f}  D_L = {d.delta_l[k]:+.3f}  trim = {d_deg:7.2f} deg"
              f"{flag}")  # fmt: skip
    full = trim_demand("paper-reentry", scale)
    peak, tp = full.peak()
    print(f"peak |trim| over the run: {np.rad2deg(peak):.2f} deg at t = {tp:.2f} s "
          f"(scale {scale:g}, Mach {full.mach:.2f})")  # fmt: skip


if __name__ == "__main__":
    main(sys.argv[1:])

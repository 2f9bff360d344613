"""Numbers quoted in docs/model.md ("Numbers at the paper's flight condition").

Run from the project root::

    python tools/model_report.py

It prints Markdown: the trimmable alpha range at V0 = 4590 m/s, h0 = 33 km for
both aero variants, the trim deflections at alpha = 0, 1, 2, 5 deg, the rates at
the moment trim (which is not a force equilibrium), and the open-loop
eigenvalues of the short-period (alpha, q) and lateral-directional
(beta, r, p, mu) blocks and of the full 9-state rigid body (V, gamma, h, alpha,
beta, mu, p, q, r) from the exact Jacobian of ``ghvppc.vehicle.eom.derivative``
(:func:`ghvppc.vehicle.linearize.jacobians`).
"""

from __future__ import annotations

import math

import numpy as np

from ghvppc.aero import pieces
from ghvppc.vehicle import layout as L
from ghvppc.vehicle.eom import derivative, new_work
from ghvppc.vehicle.linearize import jacobians
from ghvppc.vehicle.params import PlantParams
from ghvppc.vehicle.trim import trim

V0 = 4590.0
H0 = 33000.0
VARIANTS = ("faithful", "paper")
SHORT_PERIOD = [L.S_ALPHA, L.S_Q]
LATERAL = [L.S_BETA, L.S_R, L.S_P, L.S_MU]
RIGID = [L.S_V, L.S_GAMMA, L.S_H, L.S_ALPHA, L.S_BETA, L.S_MU, L.S_P, L.S_Q, L.S_R]
NO_D = np.zeros((0, L.N_DCOL))


def rates(x: np.ndarray, P: np.ndarray) -> np.ndarray:
    out = np.zeros(L.N_STATE)
    derivative(0.0, x, x[12:15].copy(), P, NO_D, new_work(), out)
    return out


def trimmed(plant: PlantParams, alpha_deg: float):
    a = math.radians(alpha_deg)
    tr = trim(V0, H0, a, plant=plant)
    return tr, tr.state(V0, H0, a)


def ok(plant: PlantParams, alpha_deg: float) -> bool:
    tr, _ = trimmed(plant, alpha_deg)
    return bool(tr.within_limits and np.max(np.abs(tr.residual)) < 1e-10)


def trimmable_intervals(plant: PlantParams, lo: float, hi: float, step: float = 0.01):
    """Maximal alpha intervals (deg) in [lo, hi] where the trim converges within +-20 deg.

    Scanned every ``step`` deg, each edge refined by bisection to 1e-5 deg.
    """
    grid = np.round(np.arange(lo, hi + step / 2, step), 10)
    flags = np.array([ok(plant, a) for a in grid])
    intervals = []
    k = 0
    while k < len(grid):
        if not flags[k]:
            k += 1
            continue
        start = k
        while k + 1 < len(grid) and flags[k + 1]:
            k += 1
        end = k

        def edge(inside: float, outside: float) -> float:
            for _ in range(40):
                mid = 0.5 * (inside + outside)
                if ok(plant, mid):
                    inside = mid
                else:
                    outside = mid
                if abs(inside - outside) < 1e-5:
                    break
            return inside

        a0 = edge(grid[start], grid[start - 1]) if start > 0 else grid[start]
        a1 = edge(grid[end], grid[end + 1]) if end + 1 < len(grid) else grid[end]
        intervals.append((a0, a1, start == 0, end + 1 == len(grid)))
        k += 1
    return intervals


def fmt_eig(ev: np.ndarray) -> str:
    parts = []
    for z in sorted(ev, key=lambda z: (-z.real, z.imag)):
        if abs(z.imag) < 1e-9:
            parts.append(f"{z.real:+.4f}")
        else:
            parts.append(f"{z.real:+.4f}{z.imag:+.4f}j")
    return ", ".join(parts)


def divergence(ev: np.ndarray) -> str:
    pos = sorted({round(z.real, 6) for z in ev if z.real > 1e-3 and abs(z.imag) < 1e-9})
    pos = [p for p in pos if p > 0.1]
    if not pos:
        return "none faster than 10 s"
    return ", ".join(f"tau = {1 / p:.3f} s (doubling {math.log(2) / p:.3f} s)" for p in pos[::-1])


def main() -> None:
    print(f"Flight condition: V0 = {V0:.0f} m/s, h0 = {H0:.0f} m, beta = mu = gamma = 0,")
    print("p = q = r = 0 (moment trim with the deflection limit +-20 deg).")
    print()
    print("### Trimmable angle-of-attack range")
    print()
    print("Scan every 0.01 deg from -20 to 40 deg, edges bisected; all three trim")
    print("deflections within +-20 deg and moment residual < 1e-10.  The fit is valid for")
    print("alpha_poly in [0, 12], i.e. alpha in [0, 12] deg (faithful) or")
    print("[0, 137.5] deg (paper variant, alpha_poly = 5 alpha[rad]).")
    print()
    print("| variant | trimmable intervals (deg) | inside the fit range (deg) |")
    print("|---|---|---|")
    for variant in VARIANTS:
        plant = PlantParams(aero_variant=variant)
        ivs = trimmable_intervals(plant, -20.0, 40.0)
        text = []
        for a0, a1, open_lo, open_hi in ivs:
            lo = f"<= {a0:.2f}" if open_lo else f"{a0:.2f}"
            hi = f">= {a1:.2f}" if open_hi else f"{a1:.2f}"
            text.append(f"[{lo}, {hi}]")
        fit_hi = 12.0 if variant == "faithful" else math.degrees(12.0 / 5.0)
        inside = [
            (max(a0, 0.0), min(a1, fit_hi)) for a0, a1, _, _ in ivs if a1 >= 0 and a0 <= fit_hi
        ]
        itext = ", ".join(f"[{a:.2f}, {b:.2f}]" for a, b in inside)
        print(f"| {variant} | {'; '.join(text)} | {itext} |")
    print()
    print("### Trim deflections (deg) and rates at the moment trim")
    print()
    print("| variant | alpha (deg) | delta_e = delta_a | delta_r | within +-20 | alpha_dot (rad/s) "
          "| V_dot (m/s^2) | Newton iterations |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for variant in VARIANTS:
        plant = PlantParams(aero_variant=variant)
        P = plant.pack()
        for a in (0.0, 1.0, 2.0, 5.0):
            tr, x = trimmed(plant, a)
            xd = rates(x, P)
            de, da, dr = np.degrees(tr.deflections)
            assert abs(de - da) < 1e-9
            print(f"| {variant} | {a:.0f} | {de:+.4f} | {dr:+.1e} | {tr.within_limits} | "
                  f"{xd[L.S_ALPHA]:+.3e} | {xd[L.S_V]:+.4f} | {tr.iterations} |")  # fmt: skip
    print()
    print("### Open-loop eigenvalues (s^-1)")
    print()
    print("Exact Jacobian of `derivative` at the moment trim (`ghvppc.linearize`, complex")
    print("step of the plant's own source).  Short period = the")
    print("(alpha, q) block, lateral-directional = the (beta, r, p, mu) block, rigid body =")
    print("the 9 states V, gamma, h, alpha, beta, mu, p, q, r (chi, x, y are ignorable).")
    print()
    print("| variant | alpha (deg) | short period | lateral-directional | rigid body (9 states) |")
    print("|---|---|---|---|---|")
    summary = []
    for variant in VARIANTS:
        plant = PlantParams(aero_variant=variant)
        P = plant.pack()
        for a in (0.0, 1.0):
            _tr, x = trimmed(plant, a)
            J, _B = jacobians(x, plant)
            sp = np.linalg.eigvals(J[np.ix_(SHORT_PERIOD, SHORT_PERIOD)])
            lat = np.linalg.eigvals(J[np.ix_(LATERAL, LATERAL)])
            full = np.linalg.eigvals(J[np.ix_(RIGID, RIGID)])
            print(f"| {variant} | {a:.0f} | {fmt_eig(sp)} | {fmt_eig(lat)} | {fmt_eig(full)} |")
            summary.append((variant, a, divergence(sp), divergence(lat)))
    print()
    print("Divergence time constants (1 / lambda of the positive real eigenvalues):")
    print()
    for variant, a, sp, lat in summary:
        print(f"- {variant}, alpha = {a:.0f} deg: pitch {sp}; lateral {lat}")
    print()
    print("### Directional stability and the sign of the yaw transfer")
    print()
    for variant in VARIANTS:
        plant = PlantParams(aero_variant=variant)
        v = plant.vehicle
        tr, _x = trimmed(plant, 1.0)
        pc = pieces(tr.mach, math.radians(1.0), *tr.deflections, variant=variant)
        cnb, cyb = float(pc["Cn_beta"]), float(pc["CY_beta"])
        plus = cnb + v.x_cg / v.b * cyb
        minus = cnb - v.x_cg / v.b * cyb
        print(f"- {variant}, M = {tr.mach:.2f}, alpha = 1 deg (trim deflections): Cn_beta = "
              f"{cnb:+.4f}, CY_beta = {cyb:+.4f} per rad; about the c.g. "
              f"Cn_beta + (x_cg/b) CY_beta = {plus:+.4f} (code, +x_cg Y); with the paper's "
              f"-x_cg Y it would be {minus:+.4f}.")  # fmt: skip


if __name__ == "__main__":
    main()

"""ghvppc.linearize: exact Jacobians, the documented open-loop roots, named signals."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ghvppc.vehicle.linearize import RIGID_STATES, jacobians, linearize, state_derivative
from ghvppc.vehicle.params import PlantParams

DOCS = Path(__file__).resolve().parents[2] / "docs" / "model.md"


def _documented_roots() -> dict[tuple[str, int], list[complex]]:
    """The 'rigid body (9 states)' column of docs/model.md §12, parsed."""
    out = {}
    row = re.compile(r"^\| (faithful|paper) \| (\d) \| [^|]+\| [^|]+\| ([^|]+) \|$")
    for line in DOCS.read_text().splitlines():
        m = row.match(line.strip())
        if m:
            vals = [complex(z.strip().replace("j", "j")) for z in m.group(3).split(",")]
            out[(m.group(1), int(m.group(2)))] = vals
    return out


def _match(a: np.ndarray, b: list[complex]) -> float:
    """Largest distance of a greedy nearest pairing of two root sets."""
    rest = list(b)
    worst = 0.0
    for z in a:
        k = int(np.argmin([abs(z - w) for w in rest]))
        worst = max(worst, abs(z - rest.pop(k)))
    return worst


def test_documented_open_loop_roots_are_reproduced():
    roots = _documented_roots()
    assert len(roots) == 4, "docs/model.md table not found"
    for (variant, a_deg), doc in roots.items():
        sys_ = linearize(4590.0, 33000.0, math.radians(a_deg), aero_variant=variant)
        ev = np.linalg.eigvals(sys_.A)
        # docs print 4 decimals: half a unit of the last digit on real and imaginary part
        assert _match(ev, doc) <= math.hypot(5e-5, 5e-5) + 1e-12, (variant, a_deg)


def test_default_call_of_the_issue():
    sys_ = linearize(4590, 33000, 0.0)
    assert list(sys_.state_labels) == list(RIGID_STATES)
    assert list(sys_.input_labels) == ["delta_e", "delta_a", "delta_r"]
    assert list(sys_.output_labels) == list(RIGID_STATES)
    tp = sys_.trim
    assert tp.velocity == 4590.0 and tp.altitude == 33000.0 and tp.alpha == 0.0
    assert tp.units["q"] == "rad/s" and tp.units["delta_e"] == "rad"
    assert tp.within_limits
    # the moment trim zeroes the angular accelerations, not the force equations
    assert max(abs(tp.xdot0[k]) for k in ("p", "q", "r")) < 1e-9
    assert tp.xdot0["V"] < 0
    d = tp.as_dict()
    assert d["deflections"] == list(tp.deflections)


def test_exact_jacobian_agrees_with_central_differences():
    """Finite differences only here, with a per-entry tolerance from their own error model.

    Central difference with step h: truncation ~ |D(h) - D(2h)| / 3 (Richardson,
    h^2 term), rounding ~ eps |f| / h.  The exact Jacobian must lie within a few of
    those of D(h).
    """
    from ghvppc.vehicle.trim import trim

    plant = PlantParams()
    a0 = math.radians(1.0)
    x0 = trim(4590.0, 33000.0, a0, plant=plant).state(4590.0, 33000.0, a0)
    A, B = jacobians(x0, plant)
    exact = np.hstack([A, B])
    eps = np.finfo(float).eps
    # |f| bound for the rounding term: the largest rate (x_dot = V) and 1
    fmag = max(float(np.abs(state_derivative(x0, plant)).max()), 1.0)
    steps = np.array([1e-3, 1e-6, 1e-6, 1e-2, 1e-2, 1e-2] + [1e-6] * 9)

    def fd(k: int, h: float) -> np.ndarray:
        xp, xm = x0.copy(), x0.copy()
        xp[k] += h
        xm[k] -= h
        return (state_derivative(xp, plant) - state_derivative(xm, plant)) / (2 * h)

    for k in range(15):
        h = steps[k]
        d1, d2 = fd(k, h), fd(k, 2 * h)
        tol = 4.0 * (np.abs(d1 - d2) / 3.0 + eps * fmag / h)
        assert np.all(np.abs(exact[:, k] - d1) <= tol), k


def test_states_subset_and_bad_input():
    sp = linearize(4590.0, 33000.0, 0.0, states=("alpha", "q"))
    full = linearize(4590.0, 33000.0, 0.0)
    ia, iq = RIGID_STATES.index("alpha"), RIGID_STATES.index("q")
    np.testing.assert_array_equal(sp.A, full.A[np.ix_([ia, iq], [ia, iq])])
    with pytest.raises(ValueError, match="did you mean 'alpha'"):
        linearize(4590.0, 33000.0, 0.0, states=("alpah",))
    with pytest.raises(ValueError, match="velocity"):
        linearize(float("nan"), 33000.0, 0.0)
    with pytest.raises(ValueError, match="aero_variant"):
        linearize(4590.0, 33000.0, 0.0, aero_variant="fast")
    with pytest.raises(ValueError, match="altitude"):
        linearize(4590.0, 1e6, 0.0)


def test_import_ghvppc_does_not_import_python_control():
    code = (
        "import sys, ghvppc; assert 'control' not in sys.modules; "
        "f = ghvppc.linearize; assert 'control' not in sys.modules; print('ok')"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "ok"

"""The production integrator on models that are not the vehicle (closed-form references).

``ghvppc.integrate.rk.make_rk_step`` takes the right-hand side; here it drives a
harmonic oscillator and a damped oscillator (two models with the same argument
types in one process, so a mix-up of their compiled steps would show), and a
torque-free rigid body (Euler's equations).

RK4 global error bound for the oscillator ``x'' = -w^2 x``
------------------------------------------------------------
In the scaled coordinates ``y = (x, v / w)`` the flow is a rotation by ``theta = w h``
per step and RK4 applied to ``y' = w J y`` is ``y_{k+1} = R(h w J) y_k`` with
``R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24`` (the method is exact on polynomials of
degree 4 of the step matrix).  On the eigenvectors of ``J`` (eigenvalues ``+-i``)
the exact step multiplies by ``e^{+-i theta}`` and RK4 by ``R(+-i theta)``, with

* ``|R(i theta) - e^{i theta}| <= theta^5 / 5!`` (Taylor remainder of ``exp`` on
  the imaginary axis), and
* ``|R(i theta)|^2 = 1 - theta^6/72 + theta^8/576 <= 1`` for ``theta^2 <= 8``.

Telescoping ``a^n - b^n = sum_k a^k (a - b) b^(n-1-k)`` with ``|a|, |b| <= 1`` gives
``|R^n - e^{i n theta}| <= n theta^5 / 120``; the eigenvectors are orthonormal, so the
error of ``y`` after ``n`` steps is at most ``n theta^5 / 120 * |y_0|``
(= ``T w^5 h^4 / 120 |y_0|``).  The bound is tight to leading order (the phase lag
per step is ``theta^5 / 120 + O(theta^7)``), so the observed error must also be at
least 0.9 of it: that separates RK4 from a lower-order or a wrongly coded method.
Round-off: ``n`` steps of a few ``eps``-relative operations, ``<= 10 n eps |y_0|``,
4e-12 here against a bound of 2.7e-8; it is added to the upper bound.

Order of every tableau: with ``theta`` small the global error is
``C n theta^(p+1)`` to leading order, so halving ``h`` (doubling ``n``) divides it by
``2^p``; accepted within 10 % (the next term is ``O(theta^2)`` = 1e-3 relative).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from ghvppc.integrate.rk import make_rk_step
from ghvppc.integrate.tableaus import TABLEAUS, get_tableau

EPS = np.finfo(np.float64).eps


@njit(inline="always")
def oscillator(t, x, u, p, data, work, dxdt):  # pragma: no cover - compiled
    """``x'' = -w^2 x`` with ``p[0] = w``; ``u``, ``data``, ``work`` unused."""
    w = p[0]
    dxdt[0] = x[1]
    dxdt[1] = -w * w * x[0]


@njit(inline="always")
def damped_forced(t, x, u, p, data, work, dxdt):  # pragma: no cover - compiled
    """``x'' + 2 z w x' + w^2 x = u[0]`` with ``p = (w, z)``; same types as ``oscillator``."""
    w, z = p[0], p[1]
    dxdt[0] = x[1]
    dxdt[1] = u[0] - 2.0 * z * w * x[1] - w * w * x[0]


@njit(inline="always")
def euler_rigid_body(t, x, u, p, data, work, dxdt):  # pragma: no cover - compiled
    """Torque-free rigid body ``J w' = (J w) x w``, principal inertias ``p``; ``work`` = J w."""
    for k in range(3):
        work[k] = p[k] * x[k]
    dxdt[0] = (work[1] * x[2] - work[2] * x[1]) / p[0]
    dxdt[1] = (work[2] * x[0] - work[0] * x[2]) / p[1]
    dxdt[2] = (work[0] * x[1] - work[1] * x[0]) / p[2]


def _run(rhs, x0, u, p, data, work, dt, n, tableau="rk4"):
    tb = get_tableau(tableau)
    step = make_rk_step(rhs)
    x = np.array(x0, dtype=np.float64)
    xn = np.empty_like(x)
    K = np.empty((tb.stages, x.size))
    xs = np.empty_like(x)
    out = np.empty((n + 1, x.size))
    out[0] = x
    for k in range(n):
        step(k * dt, x, u, p, data, dt, tb.A, tb.b, tb.c, K, xs, work, xn)
        x, xn = xn, x
        out[k + 1] = x
    return out


NONE = np.zeros(1)


def _oscillator_error(w, x0, v0, dt, n, tableau="rk4"):
    out = _run(oscillator, (x0, v0), NONE, np.array([w]), NONE, NONE, dt, n, tableau)
    t = dt * np.arange(n + 1)
    x_ref = x0 * np.cos(w * t) + v0 / w * np.sin(w * t)
    v_ref = -x0 * w * np.sin(w * t) + v0 * np.cos(w * t)
    # scaled coordinates (x, v / w): the norm the bound is stated in
    return np.hypot(out[:, 0] - x_ref, (out[:, 1] - v_ref) / w)


def test_rk4_harmonic_oscillator_within_derived_global_bound():
    w, x0, v0, dt, n = 2.0, 1.0, -0.5, 0.01, 1000
    err = _oscillator_error(w, x0, v0, dt, n)
    y0 = math.hypot(x0, v0 / w)
    theta = w * dt
    k = np.arange(n + 1)
    bound = k * theta**5 / 120.0 * y0
    roundoff = 10.0 * k * EPS * y0
    assert np.all(err <= bound + roundoff), float(np.max(err - bound))
    # tight: the leading phase error reaches the bound (a lower-order method would
    # exceed it; an exact-by-construction "integrator" would fall far below it)
    assert err[-1] >= 0.9 * bound[-1]


@pytest.mark.parametrize("name", sorted(TABLEAUS))
def test_every_tableau_has_its_order_on_the_oscillator(name):
    order = TABLEAUS[name].order
    w, dt, T = 1.0, 0.02 if order >= 2 else 0.002, 2.0
    n = round(T / dt)
    e1 = _oscillator_error(w, 1.0, 0.0, dt, n, name)[-1]
    e2 = _oscillator_error(w, 1.0, 0.0, dt / 2, 2 * n, name)[-1]
    assert e1 / e2 == pytest.approx(2.0**order, rel=0.10)


def test_two_models_with_the_same_types_get_their_own_steps():
    w, z, f, dt, n = 3.0, 0.2, 0.7, 0.005, 2000
    s1 = make_rk_step(oscillator)
    s2 = make_rk_step(damped_forced)
    assert s1 is not s2
    assert make_rk_step(oscillator) is s1  # one compilation per model
    out = _run(damped_forced, (0.0, 0.0), np.array([f]), np.array([w, z]), NONE, NONE, dt, n)
    # closed-form step response of the under-damped oscillator to a constant force f
    t = dt * np.arange(n + 1)
    wd = w * math.sqrt(1.0 - z * z)
    x_ref = f / w**2 * (1.0 - np.exp(-z * w * t) * (np.cos(wd * t) + z * w / wd * np.sin(wd * t)))
    # global RK4 error ~ T w^5 h^4 / 120 * (f / w^2) = 2.0e-9 here; 1e-8 leaves room
    # for the damping terms of the same order
    assert np.max(np.abs(out[:, 0] - x_ref)) < 1e-8
    # and the undamped model still runs as an undamped one in the same process
    err = _oscillator_error(2.0, 1.0, 0.0, 0.01, 100)
    assert err[-1] <= 100 * 0.02**5 / 120 + 1e-13


def test_torque_free_rigid_body_invariants():
    """Energy and |J w| drift at most ``T Omega^5 h^4 / 120`` (see test_rigid_body.py)."""
    J = np.array([1.0, 2.0, 3.0])
    w0 = np.array([0.3, 0.1, -0.2])
    dt, n = 0.05, 2000
    out = _run(euler_rigid_body, w0, NONE, J, NONE, np.empty(3), dt, n)
    energy = 0.5 * (out**2 @ J)
    momentum = np.linalg.norm(out * J, axis=1)
    # Omega: |w| times the inertia-ratio factor max |J_j - J_k| / J_i (= 2 here)
    omega = np.linalg.norm(w0) * max(
        abs(J[j] - J[k]) / J[i] for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1))
    )
    bound = n * dt * omega**5 * dt**4 / 120.0
    assert np.max(np.abs(energy / energy[0] - 1.0)) < bound
    assert np.max(np.abs(momentum / momentum[0] - 1.0)) < bound
    # the motion is not trivial: w changes by O(|w|)
    assert np.max(np.linalg.norm(out - w0, axis=1)) > 0.1


def test_step_without_the_private_nrt_option_falls_back(monkeypatch):
    # numba's ``_nrt`` switch is private: a numba without it must still give a
    # (reference-counted) step with the same results, not fail at import
    import numpy as np

    from ghvppc.integrate import rk
    from ghvppc.integrate.tableaus import RK4

    @njit(inline="always")
    def decay(t, x, u, p, data, work, dxdt):
        for k in range(x.shape[0]):
            dxdt[k] = -p[0] * x[k]

    args = lambda: (0.0, np.array([1.0, 2.0]), np.zeros(1), np.array([0.5]), np.zeros((0, 1)),  # noqa: E731
                    0.1, RK4.A, RK4.b, RK4.c, np.empty((4, 2)), np.empty(2), np.empty(1),
                    np.empty(2))  # fmt: skip
    out = []
    for available in (True, False):
        monkeypatch.setattr(rk, "_nrt_switch", lambda a=available: a)
        step = rk._build(decay, False, refcount=False)
        a = args()
        step(*a)
        out.append(a[-1].copy())
    np.testing.assert_array_equal(out[0], out[1])


def test_ieee_division_step_same_bits_and_no_raise() -> None:
    """``ieee_division=True`` (numba's ``error_model="numpy"``, the loop's plant step): the
    same bits as the default step when no divisor is zero, and a division by zero gives
    the IEEE inf (which the loop's health check ends as ``nonfinite_state``) instead of
    raising ``ZeroDivisionError`` out of the step."""
    from ghvppc.integrate import rk
    from ghvppc.integrate.tableaus import RK4

    @njit(inline="always")
    def ratio(t, x, u, p, data, work, dxdt):
        for k in range(x.shape[0]):
            dxdt[k] = x[k] / p[0]

    def args(p0: float) -> tuple:
        return (0.0, np.array([1.0, -2.0]), np.zeros(1), np.array([p0]), np.zeros((0, 1)),
                0.1, RK4.A, RK4.b, RK4.c, np.empty((4, 2)), np.empty(2), np.empty(1),
                np.empty(2))  # fmt: skip

    default = rk._build(ratio, False)
    ieee = rk._build(ratio, False, ieee_division=True)
    a, b = args(3.0), args(3.0)
    default(*a)
    ieee(*b)
    assert a[-1].tobytes() == b[-1].tobytes()
    with pytest.raises(ZeroDivisionError):
        default(*args(0.0))
    c = args(0.0)
    ieee(*c)
    # x/0: +inf for x = 1, -inf for x = -2; every later stage keeps the sign
    assert np.isposinf(c[-1][0]) and np.isneginf(c[-1][1])

"""The lumped deviations ``Delta_s``, ``Delta_f`` of eq. (18) along a recorded run.

The ISMC controllers model the attitude dynamics as (eq. 18, with the nominal drifts
of ``docs/controllers.md`` section 2)::

    Theta_dot = g_s omega + f_s + Delta_s,      omega_dot = g_f U + f_f + Delta_f

with ``g_s, f_s, g_f, f_f`` evaluated on the **nominal** plant.  At the actual
deflections ``U = delta`` the nominal terms are exactly the nominal plant's own
derivative (``g_s omega + f_s`` equals its ``alpha_dot, beta_dot, mu_dot``;
``g_f delta + f_f`` its ``q_dot, r_dot, p_dot`` by the definition of ``f_f``), so

    Delta_s = Theta_dot_true(t, x, delta) - Theta_dot_nominal(x, delta)
    Delta_f = omega_dot_true(t, x, delta) - omega_dot_nominal(x, delta)

evaluated at the recorded samples with the true plant (uncertainty, eq. 28
perturbations, structural deviation, disturbances) and the nominal one.  These are
the quantities Assumption 1 bounds (``|Delta_s,i| <= Delta_sE,i``,
``|Delta_f,i| <= Delta_fE,i``) and eq. (27) needs.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ghvppc._jit import njit
from ghvppc.vehicle.eom import N_WORK, derivative
from ghvppc.vehicle.layout import N_DCOL, N_STATE, S_ALPHA, S_BETA, S_MU, S_P, S_Q, S_R

__all__ = ["model_deviations"]

FloatArray = NDArray[np.float64]


@njit(cache=True)
def _deviations(t, x, u, P, D, MP, MD, ds, df):  # pragma: no cover - compiled
    pc = np.full(N_WORK, np.nan)
    xt = np.zeros(N_STATE)
    xn = np.zeros(N_STATE)
    for k in range(t.shape[0]):
        derivative(t[k], x[k], u[k], P, D, pc, xt)
        derivative(t[k], x[k], u[k], MP, MD, pc, xn)
        ds[k, 0] = xt[S_ALPHA] - xn[S_ALPHA]
        ds[k, 1] = xt[S_BETA] - xn[S_BETA]
        ds[k, 2] = xt[S_MU] - xn[S_MU]
        df[k, 0] = xt[S_Q] - xn[S_Q]
        df[k, 1] = xt[S_R] - xn[S_R]
        df[k, 2] = xt[S_P] - xn[S_P]


def model_deviations(
    t: FloatArray,
    x: FloatArray,
    u: FloatArray,
    plant: FloatArray,
    disturbances: FloatArray,
    model: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """``Delta_s`` and ``Delta_f`` at every sample of a run.

    Parameters
    ----------
    t : ndarray (n,)
        Sample times, s.
    x : ndarray (n, 18)
        States (actual deflections in ``x[:, 12:15]``).
    u : ndarray (n, 3)
        Commanded deflections (used by servo actuator models only), rad.
    plant : ndarray
        Packed true plant (``PlantParams.pack()``).
    disturbances : ndarray (m, 7)
        The true plant's disturbance table.
    model : ndarray
        Packed nominal model (the controller's, ``PlantParams.nominal().pack()``).

    Returns
    -------
    (Delta_s, Delta_f) : ndarray (n, 3) each
        ``Delta_s`` for (alpha, beta, mu), rad/s; ``Delta_f`` for (q, r, p), rad/s^2
        (the channel order of the controllers).  Rows with a non-finite state are NaN.
    """
    ta = np.ascontiguousarray(t, dtype=np.float64)
    xa = np.ascontiguousarray(x, dtype=np.float64)
    ua = np.ascontiguousarray(u, dtype=np.float64)
    n = ta.shape[0]
    ds = np.full((n, 3), np.nan)
    df = np.full((n, 3), np.nan)
    ok = np.flatnonzero(np.all(np.isfinite(xa), axis=1) & np.isfinite(ta))
    if ok.size:
        ds_ok = np.zeros((ok.size, 3))
        df_ok = np.zeros((ok.size, 3))
        D = np.ascontiguousarray(disturbances, dtype=np.float64).reshape(-1, N_DCOL)
        _deviations(
            ta[ok], xa[ok], ua[ok], np.ascontiguousarray(plant, dtype=np.float64), D,
            np.ascontiguousarray(model, dtype=np.float64), np.zeros((0, N_DCOL)), ds_ok, df_ok,
        )  # fmt: skip
        ds[ok] = ds_ok
        df[ok] = df_ok
    return ds, df

"""AttitudePD: a three-channel attitude controller in one file (a ghvppc plugin).

Run it (this file can live anywhere)::

    ghvppc run faithful-pitch-step -c path/to/attitude_pd.py:AttitudePD

or from Python::

    import ghvppc
    from attitude_pd import AttitudePD
    result = ghvppc.simulate("faithful-pitch-step", controller=AttitudePD(kp_alpha=50.0))

The law, per channel ``X`` in (alpha, beta, mu), with the error ``e = X - X_cmd``::

    v_X = -(kp e + ki integral(e) + kd de/dt)

where ``de/dt`` is approximated by a body rate: ``alpha' ~ q``, ``beta' ~ -r``,
``mu' ~ p`` (small angles).  The integrator finds the new trim after a command
step: on this vehicle the trim elevon moves about 8 deg per degree of alpha, so a PD
alone would stall far from the command.  The three surfaces are mixed as

    delta_e = u0_e + v_alpha - v_mu      (left elevon)
    delta_a = u0_a + v_alpha + v_mu      (right elevon)
    delta_r = u0_r + v_beta              (rudder)

with ``u0`` the deflections at the start (the trim).  Sign structure and the lateral
gains follow ghvppc's ``lqr`` baseline on the same linearisation; the pitch gains keep
the elevons inside +-20 deg on ``faithful-pitch-step`` (``docs/extending.md``).

How a compiled plugin works: ``reset`` and ``step`` are ``@njit`` functions with the
built-in controllers' signatures, so ghvppc compiles them *into* its closed loop.
They see only float64 arrays: the parameters ``CP`` (from :meth:`AttitudePD.pack`),
the controller state ``CS`` (``state_size`` long, owned by the loop, one per run) and
the nominal plant parameters ``MP`` (unused here).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ghvppc.control.diagnostics import G_E
from ghvppc.layout import Layout, entry
from ghvppc.vehicle.layout import S_ALPHA, S_DE, S_P, S_Q, S_R

_CH = ("alpha", "beta", "mu")
#: the parameter array CP, declared once (names, units, meaning): ``pack()`` fills it
PARAMS = Layout(
    "AttitudePD parameters",
    [
        entry("KP", "kp", "1", "proportional gains on the angle errors", size=3, labels=_CH),
        entry("KI", "ki", "1/s", "integral gains", size=3, labels=_CH),
        entry("KD", "kd", "s", "rate gains on q, -r, p", size=3, labels=_CH),
    ],
)
#: the controller state CS
STATE = Layout(
    "AttitudePD state",
    [
        entry("CS_INT", "integral", "rad s", "integrals of the angle errors", size=3, labels=_CH),
        entry(
            "CS_U0",
            "u0",
            "rad",
            "deflections at the reset (trim)",
            size=3,
            labels=("delta_e", "delta_a", "delta_r"),
        ),
    ],
)
# the kernels index with plain module-level ints (numba freezes them as constants)
KP, KI, KD = PARAMS.index("kp"), PARAMS.index("ki"), PARAMS.index("kd")
CS_INT, CS_U0 = STATE.index("integral"), STATE.index("u0")
N_PARAMS, N_STATE = PARAMS.size, STATE.size


@njit(cache=False)
def _reset(t, x, cmd, dt, CP, CS, MP):
    """Start of a run: clear the integrators, remember the trim deflections."""
    for j in range(3):
        CS[CS_INT + j] = 0.0
        CS[CS_U0 + j] = x[S_DE + j]


@njit(cache=False)
def _step(t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag):
    """One sample: three PID-like channels, then the surface mixing."""
    rate = (x[S_Q], -x[S_R], x[S_P])  # approximate d/dt of alpha, beta, mu
    v = np.empty(3)
    for j in range(3):
        e = x[S_ALPHA + j] - cmd[j]
        CS[CS_INT + j] += e * dt
        v[j] = -(CP[KP + j] * e + CP[KI + j] * CS[CS_INT + j] + CP[KD + j] * rate[j])
        diag[G_E + j] = e  # the error, in ghvppc's diagnostics layout
    u_out[0] = CS[CS_U0 + 0] + v[0] - v[2]
    u_out[1] = CS[CS_U0 + 1] + v[0] + v[2]
    u_out[2] = CS[CS_U0 + 2] + v[1]


class AttitudePD:
    """Three-channel PD attitude controller with trim integrators (a ghvppc plugin).

    Parameters
    ----------
    kp_alpha, kp_beta, kp_mu : float
        Proportional gains on the angle errors, rad of surface per rad (>= 0).
    ki_alpha, ki_beta, ki_mu : float
        Integral gains, 1/s (>= 0).
    kd_alpha, kd_beta, kd_mu : float
        Rate gains on q, -r, p, s (>= 0).
    """

    name = "attitude-pd"
    description = "three-channel PD with trim integrators (examples/controllers/attitude_pd.py)"
    state_size = N_STATE
    reset = staticmethod(_reset)
    step = staticmethod(_step)

    def __init__(
        self,
        kp_alpha: float = 40.0,
        kp_beta: float = 35.0,
        kp_mu: float = 13.5,
        ki_alpha: float = 40.0,
        ki_beta: float = 0.0,
        ki_mu: float = 0.0,
        kd_alpha: float = 8.0,
        kd_beta: float = 7.4,
        kd_mu: float = 2.5,
    ) -> None:
        gains = {
            "kp_alpha": kp_alpha, "kp_beta": kp_beta, "kp_mu": kp_mu,
            "ki_alpha": ki_alpha, "ki_beta": ki_beta, "ki_mu": ki_mu,
            "kd_alpha": kd_alpha, "kd_beta": kd_beta, "kd_mu": kd_mu,
        }  # fmt: skip
        for key, value in gains.items():
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise TypeError(f"{key} must be a number, got {value!r}")
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{key} must be finite and >= 0, got {value!r}")
        self.gains = {k: float(v) for k, v in gains.items()}

    def pack(self) -> np.ndarray:
        """The parameter array ``CP`` (layout :data:`PARAMS`)."""
        g = self.gains
        return PARAMS.pack({kind: [g[f"{kind}_{ch}"] for ch in _CH] for kind in PARAMS.names})

    def settings(self) -> dict[str, float]:
        """The gains, stored with every result."""
        return dict(self.gains)

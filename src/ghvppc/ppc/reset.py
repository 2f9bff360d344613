"""Per-step PPC kernels: performance constraint resetting (PCR, §3.1 Step 2, Fig. 4).

Two schemes share one output tuple
``(eps, deps_de, deps_dt, rho_L, rho_U, reset_flag, outside_flag)`` (indices
``OUT_*`` in :mod:`ghvppc.ppc.params`); flags are 0.0/1.0 floats so the tuple is a
homogeneous ``UniTuple(float64, 7)`` inside numba code.

Novel scheme, one step (:func:`novel_step`)
-------------------------------------------
1. *PCR update* (:func:`pcr_update`): evaluate the current funnel at ``t_r = t - t0``.
   If the error is at or outside it (``e <= rho_L + w`` or ``e >= rho_U - w`` with
   ``w = trigger_margin (rho_U - rho_L)``, ``w = 0`` by default), the convergence period
   ends and a new one starts: ``t0 := t`` (so ``t_r = 0``), ``e0 := e``,
   ``s_c := aac_factor(e0)``, ``g02_eff := max(g02, (1+m)|e0|/|s_c|)`` (new bounds that
   contain e0 with relative margin m), ``reset_count += 1``.  At most one reset per call.
   With ``aac_rule = running_peak`` (default) the new period then follows the error
   while ``|e|`` keeps growing: each sample with ``|e| > |e0|`` restarts the period at
   ``(t, e)`` (not counted as a reset), so its AAC factor is set by the peak error;
   the search ends at the first sample with ``|e| <= |e0|``.
2. Bounds and T2 are evaluated *after* the update, so in the novel scheme the transform is
   evaluated inside its funnel (the ``outside`` flag can only be raised when the
   enlarged bound hits ``BOUND_CAP``, i.e. for |e| of order 1e300, or for NaN).

A state array whose ``NS_T0`` entry is NaN (as made by :func:`novel_state_new`) is
initialised on the first step from that step's (t, e) — this is the initial period, not a
reset.

Conventional scheme (:func:`conventional_step`)
-----------------------------------------------
Eq. (8) funnel ``(-k_L rho, k_U rho)`` with k_L, k_U fixed from the sign of e(0) via M
(eq. 4), transform T1 (eq. 9), no AAC, no reset.  Leaving the funnel raises the outside
flag (and increments ``CS_OUTSIDE_COUNT``); the outputs stay finite through the kappa
clamp.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ghvppc._jit import njit
from ghvppc.ppc.params import (
    CP_KAPPA_MIN,
    CP_L,
    CP_M,
    CP_RHO0,
    CP_RHO_INF,
    CS_E0,
    CS_KL,
    CS_KU,
    CS_LAST_OUTSIDE,
    CS_OUTSIDE_COUNT,
    CS_SIZE,
    CS_T0,
    NP_A,
    NP_AAC_RULE,
    NP_CONTAIN_MARGIN,
    NP_ETA,
    NP_G01,
    NP_G02,
    NP_KAPPA_MIN,
    NP_LAMBDA,
    NP_TRIGGER_MARGIN,
    NP_XI,
    NP_Z0,
    NP_ZETA,
    NS_E0,
    NS_G02_EFF,
    NS_LAST_RESET,
    NS_PEAK_SEARCH,
    NS_RESET_COUNT,
    NS_SC,
    NS_SIZE,
    NS_T0,
    OUT_SIZE,
    ConventionalPPCParams,
    NovelPPCParams,
)
from ghvppc.ppc.performance import (
    aac_factor,
    aac_initial_bound,
    exp_decay,
    exp_performance,
    novel_bounds_decays,
    novel_bounds_p,
)
from ghvppc.ppc.transforms import conventional_gains, t1_eval, t2_eval

__all__ = [
    "PPCOutput",
    "PPCTrace",
    "PrescribedPerformance",
    "conventional_init",
    "conventional_run",
    "conventional_state_new",
    "conventional_step",
    "novel_current_bounds",
    "novel_init",
    "novel_run",
    "novel_start_period",
    "novel_state_new",
    "novel_step",
    "pcr_update_bounds_decays",
    "period_decays",
    "pcr_update",
]

FloatArray = NDArray[np.float64]
StepTuple = tuple[float, float, float, float, float, float, float]


# =========================================================================== novel scheme
@njit(cache=True)
def novel_start_period(t: float, e: float, params: FloatArray, state: FloatArray) -> None:
    """Start a convergence period at time ``t`` with error ``e`` (mutates ``state``).

    Sets ``NS_T0 = t``, ``NS_E0 = e``, ``NS_SC = aac_factor(e)`` and
    ``NS_G02_EFF = aac_initial_bound(e, s_c, g02, m)``; counters are left unchanged.

    Parameters
    ----------
    t, e : float
        Time and error at the period start.
    params : ndarray
        Packed novel parameters (``NP_*``).
    state : ndarray
        Channel state (``NS_*``), modified in place.
    """
    s_c = aac_factor(e, params[NP_Z0], params[NP_A])
    state[NS_T0] = t
    state[NS_E0] = e
    state[NS_SC] = s_c
    state[NS_G02_EFF] = aac_initial_bound(e, s_c, params[NP_G02], params[NP_CONTAIN_MARGIN])


@njit(cache=True)
def novel_init(t0: float, e0: float, params: FloatArray, state: FloatArray) -> None:
    """Initialise a channel state: first convergence period, zero resets.

    Parameters
    ----------
    t0, e0 : float
        Start time and initial error.
    params : ndarray
        Packed novel parameters.
    state : ndarray
        Channel state of length ``NS_SIZE``, overwritten.
    """
    novel_start_period(t0, e0, params, state)
    state[NS_RESET_COUNT] = 0.0
    state[NS_LAST_RESET] = 0.0
    state[NS_PEAK_SEARCH] = 0.0


@njit(cache=True, inline="always")
def novel_current_bounds(
    t: float, params: FloatArray, state: FloatArray
) -> tuple[float, float, float, float]:
    """Bounds of the current period at absolute time ``t``.

    Parameters
    ----------
    t : float
        Absolute time (the funnel is evaluated at ``t - state[NS_T0]``).
    params, state : ndarray
        Packed parameters and channel state.

    Returns
    -------
    tuple of float
        ``(rho_L, rho_L_dot, rho_U, rho_U_dot)``.
    """
    return novel_bounds_p(t - state[NS_T0], state[NS_SC], state[NS_G02_EFF], params)


@njit(cache=True, inline="always")
def pcr_update_bounds(
    t: float, e: float, params: FloatArray, state: FloatArray
) -> tuple[float, float, float, float, float]:
    """:func:`pcr_update`, also returning the bounds of the period it leaves in place.

    The bounds the PCR test evaluates are those of the current period; when no new
    period starts they *are* the bounds after the update, so they are returned
    instead of being computed a second time (four ``exp``/``expm1`` per call saved;
    the values are the same floating-point results).

    Returns
    -------
    tuple of float
        ``(reset_flag, rho_L, rho_L_dot, rho_U, rho_U_dot)`` with the bounds of the
        period current after the update, at ``t``.
    """
    d1, r1, d2, r2 = period_decays(t, params, state)
    return pcr_update_bounds_decays(t, e, params, state, d1, r1, d2, r2)


@njit(cache=True, inline="always")
def period_decays(
    t: float, params: FloatArray, state: FloatArray
) -> tuple[float, float, float, float]:
    """``exp_decay`` of ``lam (t - t0)`` and ``eta (t - t0)`` for the current period
    (``t0 = state[NS_T0]``): the ``(d1, r1, d2, r2)`` of :func:`pcr_update_bounds_decays`."""
    tr = t - state[NS_T0]
    d1, r1 = exp_decay(params[NP_LAMBDA] * tr)
    d2, r2 = exp_decay(params[NP_ETA] * tr)
    return d1, r1, d2, r2


@njit(cache=True, inline="always")
def pcr_update_bounds_decays(
    t: float,
    e: float,
    params: FloatArray,
    state: FloatArray,
    d1: float,
    r1: float,
    d2: float,
    r2: float,
) -> tuple[float, float, float, float, float]:
    """:func:`pcr_update_bounds` with the current period's decays given.

    ``(d1, r1) = exp_decay(lam (t - t0))`` and ``(d2, r2) = exp_decay(eta (t - t0))``
    for the period current on entry (``t0 = state[NS_T0]``): the PCR test evaluates
    its bounds from them, so a caller with several channels at the same exponents
    computes each decay once (the same floats as :func:`pcr_update_bounds`).  A new
    period (first call, running peak, reset) evaluates its own bounds.
    """
    if math.isnan(state[NS_T0]):
        novel_init(t, e, params, state)
        rl, rld, ru, rud = novel_current_bounds(t, params, state)
        return 0.0, rl, rld, ru, rud
    state[NS_LAST_RESET] = 0.0
    if state[NS_PEAK_SEARCH] != 0.0:
        if abs(e) > abs(state[NS_E0]):
            # running peak: the period that the reset started begins at the largest
            # error of its growth (the paper's "initial maximum error"); not a reset
            novel_start_period(t, e, params, state)
            rl, rld, ru, rud = novel_current_bounds(t, params, state)
            return 0.0, rl, rld, ru, rud
        state[NS_PEAK_SEARCH] = 0.0
    rho_L, rho_L_dot, rho_U, rho_U_dot = novel_bounds_decays(
        state[NS_SC], params[NP_LAMBDA], params[NP_ETA], params[NP_ZETA], params[NP_XI],
        params[NP_G01], state[NS_G02_EFF], d1, r1, d2, r2,
    )  # fmt: skip
    band = params[NP_TRIGGER_MARGIN] * (rho_U - rho_L)
    if e <= rho_L + band or e >= rho_U - band:
        novel_start_period(t, e, params, state)
        state[NS_RESET_COUNT] += 1.0
        state[NS_LAST_RESET] = 1.0
        state[NS_PEAK_SEARCH] = 1.0 if params[NP_AAC_RULE] != 0.0 else 0.0
        rl, rld, ru, rud = novel_current_bounds(t, params, state)
        return 1.0, rl, rld, ru, rud
    return 0.0, rho_L, rho_L_dot, rho_U, rho_U_dot


@njit(cache=True)
def pcr_update(t: float, e: float, params: FloatArray, state: FloatArray) -> float:
    """Performance constraint resetting: end the period if ``e`` left the funnel.

    Parameters
    ----------
    t, e : float
        Current time and error.
    params : ndarray
        Packed novel parameters.
    state : ndarray
        Channel state, modified in place (NaN ``NS_T0`` -> initialised, no reset).

    Returns
    -------
    float
        1.0 if a reset happened, else 0.0 (also stored in ``NS_LAST_RESET``).
    """
    return pcr_update_bounds(t, e, params, state)[0]


@njit(cache=True)
def novel_step(t: float, e: float, params: FloatArray, state: FloatArray) -> StepTuple:
    """One step of the novel scheme: PCR update, then bounds and clamped T2.

    Parameters
    ----------
    t, e : float
        Current time and error.
    params : ndarray
        Packed :class:`~ghvppc.ppc.params.NovelPPCParams`.
    state : ndarray
        Channel state (``NS_*``), modified in place.

    Returns
    -------
    tuple of float
        ``(eps, deps_de, deps_dt, rho_L, rho_U, reset_flag, outside_flag)``.
    """
    reset, rho_L, rho_L_dot, rho_U, rho_U_dot = pcr_update_bounds(t, e, params, state)
    eps, de, dt, outside = t2_eval(e, rho_L, rho_L_dot, rho_U, rho_U_dot, params[NP_KAPPA_MIN])
    return eps, de, dt, rho_L, rho_U, reset, outside


# =========================================================================== conventional
@njit(cache=True)
def conventional_init(t0: float, e0: float, params: FloatArray, state: FloatArray) -> None:
    """Initialise a conventional-scheme state (gains of eq. 4 from the sign of e0).

    Parameters
    ----------
    t0, e0 : float
        Start time and initial error e(0).
    params : ndarray
        Packed conventional parameters (``CP_*``).
    state : ndarray
        Channel state of length ``CS_SIZE``, overwritten.
    """
    k_L, k_U = conventional_gains(e0, params[CP_M])
    state[CS_T0] = t0
    state[CS_E0] = e0
    state[CS_KL] = k_L
    state[CS_KU] = k_U
    state[CS_OUTSIDE_COUNT] = 0.0
    state[CS_LAST_OUTSIDE] = 0.0


@njit(cache=True)
def conventional_step(t: float, e: float, params: FloatArray, state: FloatArray) -> StepTuple:
    """One step of the conventional scheme (eqs. 4, 8, 9): no AAC, no reset.

    Parameters
    ----------
    t, e : float
        Current time and error.
    params : ndarray
        Packed :class:`~ghvppc.ppc.params.ConventionalPPCParams`.
    state : ndarray
        Channel state (``CS_*``), modified in place (NaN ``CS_T0`` -> initialised).

    Returns
    -------
    tuple of float
        ``(eps, deps_de, deps_dt, rho_L, rho_U, 0.0, outside_flag)``.
    """
    if math.isnan(state[CS_T0]):
        conventional_init(t, e, params, state)
    rho, rho_dot = exp_performance(
        t - state[CS_T0], params[CP_RHO0], params[CP_RHO_INF], params[CP_L]
    )
    k_L = state[CS_KL]
    k_U = state[CS_KU]
    eps, de, dt, outside = t1_eval(e, rho, rho_dot, k_L, k_U, params[CP_KAPPA_MIN])
    state[CS_LAST_OUTSIDE] = outside
    state[CS_OUTSIDE_COUNT] += outside
    return eps, de, dt, -k_L * rho, k_U * rho, 0.0, outside


# =========================================================================== array runners
@njit(cache=True)
def novel_run(
    t: FloatArray, e: FloatArray, params: FloatArray, state: FloatArray, out: FloatArray
) -> None:
    """Apply :func:`novel_step` to a sequence; row ``i`` of ``out`` gets step ``i``.

    Parameters
    ----------
    t, e : ndarray
        Times and errors, shape (n,).
    params : ndarray
        Packed novel parameters.
    state : ndarray
        Channel state, modified in place.
    out : ndarray
        Output, shape (n, ``OUT_SIZE``).
    """
    for i in range(t.size):
        r = novel_step(t[i], e[i], params, state)
        for j in range(OUT_SIZE):
            out[i, j] = r[j]


@njit(cache=True)
def conventional_run(
    t: FloatArray, e: FloatArray, params: FloatArray, state: FloatArray, out: FloatArray
) -> None:
    """Apply :func:`conventional_step` to a sequence (see :func:`novel_run`).

    Parameters
    ----------
    t, e : ndarray
        Times and errors, shape (n,).
    params : ndarray
        Packed conventional parameters.
    state : ndarray
        Channel state, modified in place.
    out : ndarray
        Output, shape (n, ``OUT_SIZE``).
    """
    for i in range(t.size):
        r = conventional_step(t[i], e[i], params, state)
        for j in range(OUT_SIZE):
            out[i, j] = r[j]


def novel_state_new() -> FloatArray:
    """Fresh novel-scheme state: NaN period (initialised by the first step), zero counts.

    Returns
    -------
    ndarray
        Shape (``NS_SIZE``,).
    """
    s = np.full(NS_SIZE, np.nan)
    s[NS_RESET_COUNT] = 0.0
    s[NS_LAST_RESET] = 0.0
    s[NS_PEAK_SEARCH] = 0.0
    return s


def conventional_state_new() -> FloatArray:
    """Fresh conventional-scheme state (initialised by the first step).

    Returns
    -------
    ndarray
        Shape (``CS_SIZE``,).
    """
    s = np.full(CS_SIZE, np.nan)
    s[CS_OUTSIDE_COUNT] = 0.0
    s[CS_LAST_OUTSIDE] = 0.0
    return s


# =========================================================================== python API
class PPCOutput(NamedTuple):
    """Result of one :meth:`PrescribedPerformance.step`."""

    eps: float
    """Transformed (virtual) error."""
    deps_de: float
    """Partial derivative d eps / d e (> 0)."""
    deps_dt: float
    """Partial derivative d eps / d t through the moving bounds."""
    rho_L: float
    """Lower bound."""
    rho_U: float
    """Upper bound."""
    reset: bool
    """A PCR reset happened in this step."""
    outside: bool
    """The raw error was at or outside the bounds used by the transform."""


class PPCTrace(NamedTuple):
    """Arrays from :meth:`PrescribedPerformance.run`, one entry per step."""

    eps: FloatArray
    deps_de: FloatArray
    deps_dt: FloatArray
    rho_L: FloatArray
    rho_U: FloatArray
    reset: NDArray[np.bool_]
    outside: NDArray[np.bool_]


class PrescribedPerformance:
    """Per-channel prescribed-performance evaluator wrapping the compiled kernels.

    Parameters
    ----------
    params : NovelPPCParams or ConventionalPPCParams
        Scheme parameters; the type selects the scheme.

    Examples
    --------
    >>> from ghvppc.ppc import NovelPPCParams, PrescribedPerformance
    >>> p = NovelPPCParams(lam=1.0, eta=2.0, zeta=0.1, xi=0.2, g01=1.0, g02=5.0, z0=0.5, a=2.0)
    >>> ppc = PrescribedPerformance(p)
    >>> ppc.reset(e0=-3.0, t0=0.0)
    >>> out = ppc.step(0.01, -2.9)
    >>> bool(out.rho_L < -2.9 < out.rho_U)
    True
    """

    def __init__(self, params: NovelPPCParams | ConventionalPPCParams) -> None:
        if not isinstance(params, NovelPPCParams | ConventionalPPCParams):
            raise TypeError("params must be NovelPPCParams or ConventionalPPCParams")
        self.params = params
        self._p = params.to_array()
        self._novel = isinstance(params, NovelPPCParams)
        self._state = novel_state_new() if self._novel else conventional_state_new()

    @property
    def scheme(self) -> str:
        """``"novel"`` or ``"conventional"``."""
        return "novel" if self._novel else "conventional"

    @property
    def param_array(self) -> FloatArray:
        """Copy of the packed parameter array."""
        return self._p.copy()

    @property
    def state(self) -> FloatArray:
        """Copy of the channel state array (layout ``NS_*`` or ``CS_*``)."""
        return self._state.copy()

    @property
    def initialized(self) -> bool:
        """Whether a period has been started (by :meth:`reset` or a first step)."""
        return not math.isnan(self._state[NS_T0 if self._novel else CS_T0])

    @property
    def reset_count(self) -> int:
        """Number of PCR resets since :meth:`reset` (always 0 for the conventional scheme)."""
        return int(self._state[NS_RESET_COUNT]) if self._novel else 0

    @property
    def outside_count(self) -> int:
        """Conventional scheme: number of steps with the error at/outside the funnel."""
        return 0 if self._novel else int(self._state[CS_OUTSIDE_COUNT])

    @property
    def period_start(self) -> float:
        """Start time t0 of the current convergence period (NaN before initialisation)."""
        return float(self._state[NS_T0 if self._novel else CS_T0])

    @property
    def s_c(self) -> float:
        """Novel scheme: AAC factor of the current period."""
        if not self._novel:
            raise AttributeError("s_c exists only for the novel scheme")
        return float(self._state[NS_SC])

    def reset(self, e0: float, t0: float = 0.0) -> None:
        """Start the first convergence period at ``t0`` with error ``e0``; clear counters.

        Parameters
        ----------
        e0 : float
            Initial error.
        t0 : float, optional
            Start time.
        """
        if self._novel:
            novel_init(float(t0), float(e0), self._p, self._state)
        else:
            conventional_init(float(t0), float(e0), self._p, self._state)

    def step(self, t: float, e: float) -> PPCOutput:
        """Advance one step (PCR update, then bounds and transform).

        Parameters
        ----------
        t, e : float
            Current time and error.

        Returns
        -------
        PPCOutput
            The step outputs.
        """
        kernel = novel_step if self._novel else conventional_step
        r = kernel(float(t), float(e), self._p, self._state)
        return PPCOutput(r[0], r[1], r[2], r[3], r[4], bool(r[5]), bool(r[6]))

    def run(self, t: ArrayLike, e: ArrayLike) -> PPCTrace:
        """Apply :meth:`step` to sequences of times and errors (continues the state).

        Parameters
        ----------
        t, e : array_like
            1-D arrays of equal length.

        Returns
        -------
        PPCTrace
            One entry per step.
        """
        tt = np.ascontiguousarray(np.asarray(t, dtype=np.float64).ravel())
        ee = np.ascontiguousarray(np.asarray(e, dtype=np.float64).ravel())
        if tt.shape != ee.shape:
            raise ValueError(f"t and e must have the same length, got {tt.size} and {ee.size}")
        out = np.empty((tt.size, OUT_SIZE))
        runner = novel_run if self._novel else conventional_run
        runner(tt, ee, self._p, self._state, out)
        return PPCTrace(
            out[:, 0].copy(),
            out[:, 1].copy(),
            out[:, 2].copy(),
            out[:, 3].copy(),
            out[:, 4].copy(),
            out[:, 5] > 0.5,
            out[:, 6] > 0.5,
        )

"""The compiled closed-loop simulation kernel.

One step ``k`` (time ``t_k = t0 + k dt``):

1. raw command at ``t_k``; prefiltered command and its derivative;
2. the sample point of the state (its trig and air data: :func:`ghvppc.vehicle.eom.sample_point`);
   controller sample on the measured state (zero-order hold), given the point;
3. actuator sample (amplitude and rate limits, or clipping of servo states);
4. record ``(t, x, u)``, diagnostics, Mach number and validity flag (every ``decim``
   steps; the result evaluates the dynamic pressure when it is first read; a
   *summary record* keeps only the groups its caller reads: :func:`record`);
5. one RK step of the whole coupled state (its first stage reads the sample point of
   step 2: the actuator sample changes only the deflection states); prefilter advance;
6. health checks: NaN/inf, divergence, aero-database validity.

A numerical failure stops the loop with a named termination code (see
:data:`TERMINATION_REASONS`); everything recorded before is kept.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from typing import Any

import numpy as np

from ghvppc._borrow import borrow, keep_alive
from ghvppc._jit import njit, rebound
from ghvppc._jitcache import covers
from ghvppc._layout import Layout, entry
from ghvppc.actuators.servo import actuator_sample
from ghvppc.control.diagnostics import (
    DIAGNOSTICS,
    G_OUTSIDE,
    G_RESET,
    G_RHO_L,
    G_RHO_U,
    N_DIAG,
)
from ghvppc.control.prefilter import prefilter_decay, prefilter_step
from ghvppc.integrate.rk import make_rk_step
from ghvppc.scenarios.commands import command_at

# the health-limit vector is declared in ghvppc.simulate.health (re-exported here)
from ghvppc.simulate.health import H_ALPHA_POLY_HI as H_ALPHA_POLY_HI
from ghvppc.simulate.health import H_ALPHA_POLY_LO as H_ALPHA_POLY_LO
from ghvppc.simulate.health import H_MACH_HI as H_MACH_HI
from ghvppc.simulate.health import H_MACH_LO as H_MACH_LO
from ghvppc.simulate.health import H_MAX_ALPHA as H_MAX_ALPHA
from ghvppc.simulate.health import H_MAX_BETA as H_MAX_BETA
from ghvppc.simulate.health import H_MAX_H as H_MAX_H
from ghvppc.simulate.health import H_MAX_RATE as H_MAX_RATE
from ghvppc.simulate.health import H_MIN_H as H_MIN_H
from ghvppc.simulate.health import H_MIN_V as H_MIN_V
from ghvppc.simulate.health import N_HEALTH as N_HEALTH
from ghvppc.simulate.health import default_health as default_health
from ghvppc.vehicle.eom import (
    N_WORK,
    PW_POINT,
    air_data_at,
    derivative_at_point,
    mach_at,
    reset_work,
    sample_point,
)
from ghvppc.vehicle.layout import (
    N_POINT,
    N_STATE,
    P_ALPHA_SCALE,
    S_ALPHA,
    S_BETA,
    S_H,
    S_P,
    S_Q,
    S_R,
    S_V,
)

#: the loop's own work array (one allocation per run; every part a borrowed view)
LOOP_WORK = Layout(
    "loop work array",
    [
        entry("LW_X_NEXT", "x_next", "SI", "state at the end of the step", size=N_STATE),
        entry("LW_X_STAGE", "x_stage", "SI", "RK stage state", size=N_STATE),
        entry("LW_PLANT", "plant_work", "1", "the plant derivative's work array", size=N_WORK),
        entry("LW_RAW", "raw_command", "rad", "raw command at t", size=3),
        entry("LW_CMD", "command", "rad", "prefiltered command", size=3),
        entry("LW_CMD_NEXT", "command_next", "rad", "prefiltered command at t + dt", size=3),
        entry("LW_CMD_DOT", "command_dot", "rad/s", "prefiltered command rate", size=3),
        entry("LW_U", "u", "rad", "deflection commands", size=3),
        entry("LW_DIAG", "diag", "1", "diagnostics row of the sample", size=N_DIAG),
        entry("LW_NAN_DIAG", "nan_diag", "1", "diagnostics row of a failed step", size=N_DIAG),
    ],
    size_const="N_LOOP_WORK",
)
# <layout LOOP_WORK>
LW_X_NEXT = 0  # 18 x x_next [SI]
LW_X_STAGE = 18  # 18 x x_stage [SI]
LW_PLANT = 36  # 369 x plant_work [1]
LW_RAW = 405  # 3 x raw_command [rad]
LW_CMD = 408  # 3 x command [rad]
LW_CMD_NEXT = 411  # 3 x command_next [rad]
LW_CMD_DOT = 414  # 3 x command_dot [rad/s]
LW_U = 417  # 3 x u [rad]
LW_DIAG = 420  # 36 x diag [1]
LW_NAN_DIAG = 456  # 36 x nan_diag [1]
N_LOOP_WORK = 492  # floats in loop work array
# </layout>
LOOP_WORK.verify(globals())

#: the controller diagnostics a *summary record* keeps (:func:`record`): the PPC bounds,
#: reset and outside flags, the only diagnostics the campaign's flags, metrics and series
#: read; the entries are those of the diagnostics layout, in its order
SUMMARY_DIAG = Layout(
    "diagnostics of a summary record",
    [
        dataclasses.replace(DIAGNOSTICS.entry(name), const=const)
        for const, name in (
            ("SD_RHO_L", "rho_lower"),
            ("SD_RHO_U", "rho_upper"),
            ("SD_RESET", "pcr_reset"),
            ("SD_OUTSIDE", "outside"),
        )
    ],
    size_const="N_SUMMARY_DIAG",
)
# <layout SUMMARY_DIAG>
SD_RHO_L = 0  # 3 x rho_lower [rad]
SD_RHO_U = 3  # 3 x rho_upper [rad]
SD_RESET = 6  # 3 x pcr_reset [1]
SD_OUTSIDE = 9  # 3 x outside [1]
N_SUMMARY_DIAG = 12  # floats in diagnostics of a summary record
# </layout>
SUMMARY_DIAG.verify(globals())

#: the integrator step for the vehicle's right-hand side (plant and actuator states
#: together); the one place where the plant's derivative is handed to the integrator
#: (compiled without reference counting: the derivative allocates nothing, and the 11
#: array arguments' incref/decref calls cost 1.65 ms of a 21 ms plant-only run; with
#: IEEE division: a division by zero gives inf/NaN, which the health check after the
#: step turns into ``nonfinite_state``, instead of raising out of the loop, and no zero
#: test precedes the ~25 divisions of a derivative: 0.45-0.5 ms of a 19 ms run)
#: The first stage reads the sample point of ``x`` that the loop wrote for the controller
#: (:func:`ghvppc.vehicle.eom.sample_point`), the other stages write their own.
rk_step = make_rk_step(
    derivative_at_point, cache=True, refcount=False, ieee_division=True, point=sample_point
)

TERM_COMPLETED = 0
TERM_NONFINITE_STATE = 1
TERM_DIVERGED = 2
TERM_NONFINITE_CONTROL = 3
TERMINATION_REASONS: tuple[str, ...] = (
    "completed",
    "nonfinite_state",
    "diverged",
    "nonfinite_control",
)

#: bits of the per-sample validity flag
F_MACH_OUT = 1
F_ALPHA_OUT = 2


@njit(cache=True, inline="always")
def _recorded_altitude(x):
    """The altitude a recorded state's air data are evaluated at (a non-finite one: 0 m)."""
    h = x[S_H]
    if not math.isfinite(h):
        h = 0.0
    return h


@njit(cache=True, inline="always")
def recorded_air_data(x):
    """``(mach, qbar)`` of a recorded state (nominal US76; a non-finite altitude reads as 0 m).

    The values the result's ``mach`` and ``qbar`` series hold
    (:func:`ghvppc.vehicle.eom.air_data_at`; the failing state of a run may have a
    non-finite altitude: it is evaluated at 0 m, its velocity kept).  The loop records
    the Mach number alone (:func:`recorded_mach`, the same float); the dynamic
    pressure is evaluated when the result's ``qbar`` is first read
    (:func:`recorded_qbar`).
    """
    mach, qbar, _rho, _a = air_data_at(_recorded_altitude(x), x[S_V])
    return mach, qbar


@njit(cache=True, inline="always")
def recorded_mach(x):
    """The Mach number of :func:`recorded_air_data`, bit for bit, without the pressure.

    What the loop records per sample (and the validity flag reads): the speed of
    sound needs the layer's temperature only, so no ``pow`` per sample (0.4-0.6 ms of
    a 100 s run, measured).
    """
    return mach_at(_recorded_altitude(x), x[S_V])


@njit(cache=True)
def recorded_qbar(x):
    """The dynamic pressure of :func:`recorded_air_data` for every row of ``x`` (n, 18), Pa."""
    out = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        out[i] = recorded_air_data(x[i])[1]
    return out


@njit(cache=True, inline="always")
def _validity(mach, x, P, H):
    """Aero-database validity bits of a recorded state at Mach number ``mach``."""
    f = 0
    if mach < H[H_MACH_LO] or mach > H[H_MACH_HI]:
        f |= F_MACH_OUT
    ap = x[S_ALPHA] * P[P_ALPHA_SCALE]
    if ap < H[H_ALPHA_POLY_LO] or ap > H[H_ALPHA_POLY_HI]:
        f |= F_ALPHA_OUT
    return f


@njit(cache=True, inline="always")
def _health(x, H):
    for k in range(x.shape[0]):
        if not math.isfinite(x[k]):
            return TERM_NONFINITE_STATE
    if abs(x[S_ALPHA]) > H[H_MAX_ALPHA] or abs(x[S_BETA]) > H[H_MAX_BETA]:
        return TERM_DIVERGED
    if abs(x[S_P]) > H[H_MAX_RATE] or abs(x[S_Q]) > H[H_MAX_RATE] or abs(x[S_R]) > H[H_MAX_RATE]:
        return TERM_DIVERGED
    if x[S_V] < H[H_MIN_V] or x[S_H] < H[H_MIN_H] or x[S_H] > H[H_MAX_H]:
        return TERM_DIVERGED
    return TERM_COMPLETED


@njit(cache=True, inline="always")
def begin_step(t, cmd_times, cmd_values, tau_f, raw, yf, ydot):
    """Raw command at ``t``; the prefiltered command ``yf`` and its derivative ``ydot``."""
    command_at(t, cmd_times, cmd_values, raw)
    if tau_f > 0.0:
        for k in range(3):
            ydot[k] = (raw[k] - yf[k]) / tau_f
    else:
        for k in range(3):
            yf[k] = raw[k]
            ydot[k] = 0.0


@njit(cache=True, inline="always")
def apply_control(x, u, P, dt):
    """Actuator sample for the commands ``u``; a non-finite command ends the run."""
    if not (math.isfinite(u[0]) and math.isfinite(u[1]) and math.isfinite(u[2])):
        return TERM_NONFINITE_CONTROL
    actuator_sample(x, u, P, dt)
    return TERM_COMPLETED


def diag_offsets(width: int) -> tuple[int, int, int, int]:
    """Columns ``(rho_lower, rho_upper, pcr_reset, outside)`` of a recorded diagnostics array.

    ``width`` is its number of columns: ``N_DIAG`` (the full record, layout
    :data:`ghvppc.control.diagnostics.DIAGNOSTICS`) or ``N_SUMMARY_DIAG`` (a summary
    record, :data:`SUMMARY_DIAG`).
    """
    if width == N_DIAG:
        return G_RHO_L, G_RHO_U, G_RESET, G_OUTSIDE
    if width == N_SUMMARY_DIAG:
        return SD_RHO_L, SD_RHO_U, SD_RESET, SD_OUTSIDE
    raise ValueError(f"recorded diagnostics have {N_DIAG} or {N_SUMMARY_DIAG} columns, not {width}")


@njit(cache=True, inline="always")
def record(
    i, t, x, yf, ydot, u, diag, flag, mach,
    out_t, out_x, out_cmd, out_cmd_dot, out_u, out_diag, out_flag, out_mach, out_summary_diag,
):  # fmt: skip
    """Store one sample at row ``i``.

    ``t, x, cmd, flag, mach`` always; each of ``out_cmd_dot``, ``out_u``, ``out_diag``
    and ``out_summary_diag`` (the :data:`SUMMARY_DIAG` columns of ``diag``) only when it has
    rows: the full record gives ``out_summary_diag`` no rows, a *summary record* gives
    ``out_cmd_dot``, ``out_u`` and ``out_diag`` none (288 instead of 528 bytes per
    sample: the memory traffic of a campaign run, whose metrics read no more).
    """
    out_t[i] = t
    out_mach[i] = mach
    for k in range(x.shape[0]):
        out_x[i, k] = x[k]
    for k in range(3):
        out_cmd[i, k] = yf[k]
    if out_cmd_dot.shape[0] > 0:
        for k in range(3):
            out_cmd_dot[i, k] = ydot[k]
    if out_u.shape[0] > 0:
        for k in range(3):
            out_u[i, k] = u[k]
    if out_diag.shape[0] > 0:
        for k in range(diag.shape[0]):
            out_diag[i, k] = diag[k]
    if out_summary_diag.shape[0] > 0:
        for k in range(3):
            out_summary_diag[i, SD_RHO_L + k] = diag[G_RHO_L + k]
            out_summary_diag[i, SD_RHO_U + k] = diag[G_RHO_U + k]
            out_summary_diag[i, SD_RESET + k] = diag[G_RESET + k]
            out_summary_diag[i, SD_OUTSIDE + k] = diag[G_OUTSIDE + k]
    out_flag[i] = flag


@njit(cache=True, inline="always")
def advance(t, x, u, P, D, dt, A, b, c, K, xs, pc, xn, yf, raw, tau_f, decay, yf_next, ydot, H):
    """One RK step of the coupled state and the prefilter; returns the health code.

    ``decay``: the prefilter's factor over the step (:func:`prefilter_decay`).
    """
    rk_step(t, x, u, P, D, dt, A, b, c, K, xs, pc, xn)
    prefilter_step(yf, raw, tau_f, decay, yf_next, ydot)
    for k in range(3):
        yf[k] = yf_next[k]
    for k in range(x.shape[0]):
        x[k] = xn[k]
    return _health(x, H)


#: the controller's kernels, bound per controller in each copy of :func:`run_loop`
#: (:func:`controller_loop`); the template itself is never compiled
controller_reset: Any = None
controller_step: Any = None


def run_loop(
    x0, t0, dt, n_steps, P, D, A, b, c, cmd_times, cmd_values, tau_f,
    CP, CS, MP, H, decim,
    out_t, out_x, out_cmd, out_cmd_dot, out_u, out_diag, out_flag, out_mach, out_summary_diag,
):  # fmt: skip
    """Run ``n_steps`` steps; fill the ``out_*`` arrays every ``decim`` steps.

    The template of every compiled loop: :func:`controller_loop` compiles a copy with
    ``controller_reset``/``controller_step`` bound to one controller's kernels (the
    step a point-taking one: :func:`point_step`).
    Returns ``(n_saved, termination_code, last_time)``.  ``out_*`` need room for
    ``n_steps // decim + 2`` samples, or no rows at all for a group :func:`record`
    may skip (``out_cmd_dot``, ``out_u``, ``out_diag``, ``out_summary_diag``: that group is
    not recorded; the full and the summary record pass the same types, so both run
    the one compiled loop).
    """
    n = x0.shape[0]
    # every array the steps touch is a borrowed view (no reference counting: see
    # ghvppc._borrow); the owners below stay alive to the end (``keep_alive``)
    x_own = x0.copy()
    K_own = np.empty((b.shape[0], n))
    w_own = np.empty(N_LOOP_WORK)
    x = borrow(x_own)
    K = borrow(K_own)
    w = borrow(w_own)
    xn = w[LW_X_NEXT : LW_X_NEXT + N_STATE]
    xs = w[LW_X_STAGE : LW_X_STAGE + N_STATE]
    pc = w[LW_PLANT : LW_PLANT + N_WORK]  # the plant's work array (a cache: first entry NaN)
    reset_work(pc)
    pt = pc[PW_POINT : PW_POINT + N_POINT]  # the sample point (controller and first stage)
    raw = w[LW_RAW : LW_RAW + 3]
    yf = w[LW_CMD : LW_CMD + 3]
    yf_next = w[LW_CMD_NEXT : LW_CMD_NEXT + 3]
    ydot = w[LW_CMD_DOT : LW_CMD_DOT + 3]
    u = w[LW_U : LW_U + 3]
    diag = w[LW_DIAG : LW_DIAG + N_DIAG]
    nan_diag = w[LW_NAN_DIAG : LW_NAN_DIAG + N_DIAG]
    for k in range(3):
        ydot[k] = 0.0
        u[k] = 0.0
    for k in range(N_DIAG):
        diag[k] = 0.0
        nan_diag[k] = np.nan
    P = borrow(P)
    D = borrow(D)
    A = borrow(A)
    b = borrow(b)
    c = borrow(c)
    cmd_times = borrow(cmd_times)
    cmd_values = borrow(cmd_values)
    CP = borrow(CP)
    CS = borrow(CS)
    MP = borrow(MP)
    H = borrow(H)
    out_t = borrow(out_t)
    out_x = borrow(out_x)
    out_cmd = borrow(out_cmd)
    out_cmd_dot = borrow(out_cmd_dot)
    out_u = borrow(out_u)
    out_diag = borrow(out_diag)
    out_flag = borrow(out_flag)
    out_mach = borrow(out_mach)
    out_summary_diag = borrow(out_summary_diag)
    # dt and tau_f are fixed: the prefilter's exp(-dt / tau_f) once per run
    decay = prefilter_decay(tau_f, dt)
    command_at(t0, cmd_times, cmd_values, raw)
    for k in range(3):
        yf[k] = raw[k]
    controller_reset(t0, x, yf, dt, CP, CS, MP)
    saved = 0
    code = TERM_COMPLETED
    t = t0
    for step in range(n_steps + 1):
        t = t0 + step * dt
        begin_step(t, cmd_times, cmd_values, tau_f, raw, yf, ydot)
        for k in range(diag.shape[0]):
            diag[k] = 0.0
        # the state's trig and air data, once for the controller and the RK step's
        # first stage (the actuator sample changes only the deflection states)
        sample_point(x, pc)
        controller_step(t, x, pt, yf, ydot, dt, CP, CS, MP, u, diag)
        code = apply_control(x, u, P, dt)
        if step % decim == 0 or step == n_steps or code != TERM_COMPLETED:
            mach = recorded_mach(x)
            record(saved, t, x, yf, ydot, u, diag, _validity(mach, x, P, H), mach,
                   out_t, out_x, out_cmd, out_cmd_dot, out_u, out_diag, out_flag,
                   out_mach, out_summary_diag)  # fmt: skip
            saved += 1
        if code != TERM_COMPLETED or step == n_steps:
            break
        code = advance(t, x, u, P, D, dt, A, b, c, K, xs, pc, xn, yf, raw, tau_f, decay, yf_next,
                       ydot, H)  # fmt: skip
        if code != TERM_COMPLETED:
            # record the failing state so the reason can be inspected
            t = t + dt
            record(saved, t, x, yf, ydot, u, nan_diag, 0, recorded_mach(x),
                   out_t, out_x, out_cmd, out_cmd_dot, out_u, out_diag, out_flag,
                   out_mach, out_summary_diag)  # fmt: skip
            saved += 1
            break
    keep_alive((x_own, K_own, w_own))
    return saved, code, t


#: a plain controller step, bound per controller in each copy of
#: :func:`step_ignoring_point`
plain_step: Any = None


def step_ignoring_point(t, x, pt, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag):  # pragma: no cover
    """A controller's plain ``step`` called as a point-taking one (``pt`` unused)."""
    plain_step(t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag)


#: point-taking adapters of plain controller steps (one per step, per process)
_ADAPTERS: dict[Any, Any] = {}


def point_step(controller: Any) -> Any:
    """The controller's point-taking step: ``step_at_point`` if it has one.

    Otherwise a compiled adapter of its plain ``step`` (:func:`step_ignoring_point`,
    inlined into the loop: the same code as a direct call of ``step``).
    """
    own = getattr(controller, "step_at_point", None)
    if own is not None:
        return own
    step = controller.step
    adapter = _ADAPTERS.get(step)
    if adapter is None:
        adapter = specialise(
            step_ignoring_point, "step_ignoring_point", {"plain_step": step},
            _tag(controller.reset, step), cache=kernels_cacheable(step), inline="always",
        )  # fmt: skip
        _ADAPTERS[step] = adapter
    return adapter


#: compiled loops, one per controller kernel pair (and per process)
_LOOPS: dict[tuple[Any, Any], Any] = {}


def _tag(reset: Any, step: Any) -> str:
    """A file-name-safe tag unique to the kernel pair (``<module>_<step>_<hash>``)."""
    names = [f"{getattr(k, 'py_func', k).__module__}.{getattr(k, 'py_func', k).__qualname__}"
             for k in (reset, step)]  # fmt: skip
    digest = hashlib.sha1("|".join(names).encode()).hexdigest()[:8]
    short = names[1].rsplit(".", 2)[-2:]
    return "_".join("".join(ch if ch.isalnum() else "_" for ch in part) for part in short) + (
        f"_{digest}"
    )


def specialise(template: Any, name: str, bindings: dict[str, Any], tag: str, **options: Any) -> Any:
    """Compile a copy of the Python function ``template`` with some globals rebound.

    The copy shares the template's code (and file: the disk cache of ghvppc's kernels
    keys it on the package sources) and gets the qualified name
    ``<template>__<tag>``, so each binding has its own cache entry.  ``options`` are
    numba's (``cache``, ``parallel``, ``nogil``).
    """
    qualname = f"{template.__qualname__}__{tag}"
    return rebound(template, bindings, name, qualname, template.__doc__, **options)


def kernels_cacheable(*kernels: Any) -> bool:
    """Whether compiled code of ``kernels`` may live in the disk cache.

    True when every kernel is defined in ghvppc's own files: the cache folder is keyed
    on a hash of those (:mod:`ghvppc._jitcache`), so an edit cannot hit stale machine
    code.  A third-party kernel's file is not covered (numba would not notice an edited
    plugin), so its loop compiles once per process.
    """
    return all(covers(getattr(k, "py_func", k)) for k in kernels)


def controller_loop(controller: Any) -> Any:
    """:func:`run_loop` compiled for one controller's ``reset``/``step`` kernels.

    ``controller`` is anything with the compiled-controller attributes ``reset(t, x,
    cmd, dt, CP, CS, MP)`` and ``step(t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out,
    diag)`` (:class:`ghvppc.control.protocol.CompiledController`): a built-in or a
    third-party controller, its class or an instance.  If it also has the optional
    ``step_at_point(t, x, pt, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag)``, the loop
    calls that one instead, with ``pt`` the sample point of ``x`` it evaluated for the
    RK step's first stage (:func:`point_step`).  numba compiles (and inlines)
    exactly that controller's kernels into the loop, nothing else.  The built-ins'
    loops are disk-cached (:func:`kernels_cacheable`); a third-party controller's
    compiles once per process.  Returns the same object for the same kernels.

    The compiled loop's signature is :func:`run_loop`'s.  It releases the GIL
    (``nogil``: the loop touches no Python object; the campaign's ``threads``
    executor runs one loop per worker thread), which changes only numba's wrapper,
    not the compiled loop.
    """
    reset, step = controller.reset, point_step(controller)
    key = (reset, step)
    loop = _LOOPS.get(key)
    if loop is None:
        cacheable = kernels_cacheable(reset, controller.step, step)
        loop = specialise(
            run_loop, "run_loop",
            {"controller_reset": reset, "controller_step": step},
            _tag(reset, step), cache=cacheable, nogil=True,
        )  # fmt: skip
        _LOOPS[key] = loop
    return loop

"""The closed loop with a user-written Python controller (mirror of ``run_loop``).

:func:`run_python_controller` performs exactly the step sequence of
:func:`ghvppc.simulate.loop.run_loop` (command, prefilter, controller sample,
actuator sample, record, RK step, prefilter advance, health check) and reuses the
same compiled kernels (``command_at``, ``prefilter_step``, ``actuator_sample``,
``rk_step`` and the loop's validity/health checks): there is no second copy of the
physics, only the controller sample is a Python call.  With a Python controller that
computes the same numbers as a compiled one the results are bit-identical.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ghvppc.control.diagnostics import N_DIAG
from ghvppc.control.prefilter import prefilter_decay
from ghvppc.scenarios.commands import command_at
from ghvppc.simulate.loop import (
    TERM_COMPLETED,
    _validity,
    advance,
    apply_control,
    begin_step,
    record,
    recorded_mach,
)
from ghvppc.vehicle.eom import new_work, sample_point

__all__ = ["run_python_controller"]

FloatArray = NDArray[np.float64]


def _controller_output(out: Any, u: FloatArray, diag: FloatArray) -> None:
    """Copy a controller's ``(u, diag)`` (or bare ``u``) into the loop's buffers."""
    if isinstance(out, tuple) and len(out) == 2:
        u_val, d_val = out
    else:
        u_val, d_val = out, None
    ua = np.asarray(u_val, dtype=np.float64).reshape(-1)
    if ua.size != 3:
        raise ValueError(f"controller returned {ua.size} deflections, expected 3")
    u[:] = ua
    if d_val is not None:
        da = np.asarray(d_val, dtype=np.float64).reshape(-1)
        if da.size > N_DIAG:
            raise ValueError(f"controller diagnostics have {da.size} entries > N_DIAG={N_DIAG}")
        diag[: da.size] = da


def run_python_controller(
    x0: FloatArray,
    t0: float,
    dt: float,
    n_steps: int,
    P: FloatArray,
    D: FloatArray,
    tableau: Any,
    cmd_times: FloatArray,
    cmd_values: FloatArray,
    tau_f: float,
    controller: Any,
    H: FloatArray,
    decim: int,
    out_t: FloatArray,
    out_x: FloatArray,
    out_cmd: FloatArray,
    out_cmd_dot: FloatArray,
    out_u: FloatArray,
    out_diag: FloatArray,
    out_flag: NDArray[np.int64],
    out_mach: FloatArray,
    out_summary_diag: FloatArray,
) -> tuple[int, int, float]:
    """Run ``n_steps`` steps with a Python ``controller``; same outputs as ``run_loop``.

    Parameters
    ----------
    x0, t0, dt, n_steps, P, D, cmd_times, cmd_values, tau_f, H, decim
        As for :func:`ghvppc.simulate.loop.run_loop`.
    tableau : ButcherTableau
        Integrator (``A, b, c``), e.g. :data:`ghvppc.integrate.tableaus.RK4`.
    controller : Controller
        Object with ``reset(t, x, cmd)`` and ``step(t, x, cmd, cmd_dot) -> (u, diag)``
        (:class:`ghvppc.control.protocol.Controller`); it receives copies of the
        state and commands.
    out_t, out_x, out_cmd, out_cmd_dot, out_u, out_diag, out_flag, out_mach : ndarray
        Output buffers with room for ``n_steps // decim + 2`` samples, filled every
        ``decim`` steps (and at the end / at a failure); as for ``run_loop``, a group
        without rows is not recorded (:func:`ghvppc.simulate.loop.record`).
    out_summary_diag : ndarray
        The summary record's diagnostics (no rows in the full record).

    Returns
    -------
    tuple
        ``(n_saved, termination_code, last_time)`` (codes of
        :data:`ghvppc.simulate.loop.TERMINATION_REASONS`).
    """
    A = np.ascontiguousarray(tableau.A, dtype=np.float64)
    b = np.ascontiguousarray(tableau.b, dtype=np.float64)
    c = np.ascontiguousarray(tableau.c, dtype=np.float64)
    n = x0.shape[0]
    x = np.array(x0, dtype=np.float64)
    xn = np.empty(n)
    K = np.empty((b.shape[0], n))
    xs = np.empty(n)
    pc = new_work()
    raw = np.empty(3)
    yf = np.empty(3)
    yf_next = np.empty(3)
    ydot = np.zeros(3)
    u = np.zeros(3)
    diag = np.zeros(N_DIAG)
    nan_diag = np.full(N_DIAG, np.nan)
    outs = (out_t, out_x, out_cmd, out_cmd_dot, out_u, out_diag, out_flag, out_mach,
            out_summary_diag)  # fmt: skip
    decay = prefilter_decay(tau_f, dt)
    command_at(t0, cmd_times, cmd_values, raw)
    yf[:] = raw
    controller.reset(t0, x.copy(), yf.copy())
    saved = 0
    code = TERM_COMPLETED
    t = t0
    for step in range(n_steps + 1):
        t = t0 + step * dt
        begin_step(t, cmd_times, cmd_values, tau_f, raw, yf, ydot)
        diag[:] = 0.0
        _controller_output(controller.step(t, x.copy(), yf.copy(), ydot.copy()), u, diag)
        code = int(apply_control(x, u, P, dt))
        if step % decim == 0 or step == n_steps or code != TERM_COMPLETED:
            mach = recorded_mach(x)
            record(saved, t, x, yf, ydot, u, diag, _validity(mach, x, P, H), mach, *outs)
            saved += 1
        if code != TERM_COMPLETED or step == n_steps:
            break
        sample_point(x, pc)  # the RK step's first stage reads it (run_loop: for the controller)
        code = int(
            advance(
                t, x, u, P, D, dt, A, b, c, K, xs, pc, xn, yf, raw, tau_f, decay, yf_next, ydot, H
            )
        )
        if code != TERM_COMPLETED:
            t = t + dt
            record(saved, t, x, yf, ydot, u, nan_diag, 0, recorded_mach(x), *outs)
            saved += 1
            break
    return saved, code, t

"""Compiled dispatch from a controller kind to its step and reset kernels.

Every built-in controller keeps its parameters in a float64 array ``CP`` and
its internal state (integrators, filters, PPC periods, scratch) in a float64
array ``CS`` that it mutates.  ``MP`` is the *nominal* packed plant-parameter
vector (the controller's model; it never sees the true perturbed plant).

Signature of a step: ``controller_step(kind, t, x, cmd, cmd_dot, dt, CP, CS, MP,
u_out, diag)`` writes the deflection commands (rad) into ``u_out`` and the
diagnostics (layout :mod:`ghvppc.control.diagnostics`) into ``diag``.

Kinds: ``KIND_FIXED`` (:mod:`~ghvppc.control.fixed`), ``KIND_NPPC``, ``KIND_PPC``
and ``KIND_DSMC`` (one dual-loop ISMC kernel, :mod:`~ghvppc.control.ismc`, in
the modes novel PPC / conventional PPC / raw errors) and ``KIND_PID``
(:mod:`~ghvppc.control.pid`).  An unknown kind commands zero deflections.
"""

from __future__ import annotations

from ghvppc._jit import njit
from ghvppc.control.fixed import fixed_step
from ghvppc.control.ismc import (
    MODE_CONVENTIONAL,
    MODE_NOVEL,
    MODE_RAW,
    ismc_reset,
    ismc_step,
)
from ghvppc.control.pid import pid_reset, pid_step

KIND_FIXED = 0
KIND_NPPC = 1
KIND_PPC = 2
KIND_DSMC = 3
KIND_PID = 4
#: kind -> name (the registry, :mod:`ghvppc.control.registry`, holds the rest)
KIND_NAMES: tuple[str, ...] = ("fixed", "nppc", "ppc", "dsmc", "pid")


@njit(cache=True)
def controller_reset(kind, t, x, cmd, dt, CP, CS, MP):
    """Initialise the controller state ``CS`` at the start of a run."""
    if kind == KIND_NPPC:
        ismc_reset(MODE_NOVEL, t, x, cmd, CP, CS)
    elif kind == KIND_PPC:
        ismc_reset(MODE_CONVENTIONAL, t, x, cmd, CP, CS)
    elif kind == KIND_DSMC:
        ismc_reset(MODE_RAW, t, x, cmd, CP, CS)
    elif kind == KIND_PID:
        pid_reset(t, x, cmd, CP, CS, MP)
    else:
        for k in range(CS.shape[0]):
            CS[k] = 0.0


@njit(cache=True)
def controller_step(kind, t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag):
    """One controller sample (zero-order hold over the following step)."""
    if kind == KIND_FIXED:
        fixed_step(x, cmd, CP, u_out, diag)
    elif kind == KIND_NPPC:
        ismc_step(MODE_NOVEL, t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag)
    elif kind == KIND_PPC:
        ismc_step(MODE_CONVENTIONAL, t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag)
    elif kind == KIND_DSMC:
        ismc_step(MODE_RAW, t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag)
    elif kind == KIND_PID:
        pid_step(t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag)
    else:
        for k in range(3):
            u_out[k] = 0.0

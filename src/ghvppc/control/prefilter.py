"""First-order command prefilter (paper §4: time constant 0.3 s).

The raw command is held over each step (zero-order hold) and the filter state is
advanced with the exact discrete solution, so the filtered command is
continuous and its derivative ``(raw - filtered) / tau`` is exact for the held
input.
"""

from __future__ import annotations

import math

from ghvppc._jit import njit


@njit(cache=True, inline="always")
def prefilter_decay(tau, dt):
    """The filter's factor over one step, ``exp(-dt / tau)`` (0 when ``tau <= 0``).

    ``dt`` and ``tau`` are fixed for a run, so the loop evaluates it once per run and
    passes it to every :func:`prefilter_step` (the same float as evaluating it per
    step: one ``exp`` per step fewer).
    """
    if tau <= 0.0:
        return 0.0
    return math.exp(-dt / tau)


@njit(cache=True, inline="always")
def prefilter_step(y, raw, tau, decay, y_out, ydot_out):
    """Advance the filter ``tau y' + y = raw`` by one step for each channel.

    Parameters
    ----------
    y : ndarray
        Filter state (filtered command) at the start of the step.
    raw : ndarray
        Raw command held over the step.
    tau : float
        Time constant, s (``tau <= 0`` means no filter: y = raw, derivative 0).
    decay : float
        ``prefilter_decay(tau, dt)`` of the step ``dt``.
    y_out, ydot_out : ndarray
        Filtered command at the end of the step and its derivative there.
    """
    if tau <= 0.0:
        for k in range(y.shape[0]):
            y_out[k] = raw[k]
            ydot_out[k] = 0.0
        return
    for k in range(y.shape[0]):
        yn = raw[k] + (y[k] - raw[k]) * decay
        y_out[k] = yn
        ydot_out[k] = (raw[k] - yn) / tau

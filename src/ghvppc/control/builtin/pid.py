"""PID: the cascaded PID baseline (angle PI -> rate PI -> ``g_f`` allocation).

Kernels :mod:`ghvppc.control.pid`; parameters :class:`ghvppc.control.params.PIDParams`
(gains from ``ghvppc tune``, ``docs/tuning.md``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ghvppc._jit import njit
from ghvppc.control.ismc import KERNEL_OPTIONS
from ghvppc.control.params import PIDParams
from ghvppc.control.pid import N_PID_STATE, pid_reset, pid_step
from ghvppc.control.protocol import ParametrisedController

if TYPE_CHECKING:
    from ghvppc.vehicle.params import PlantParams

__all__ = ["PID"]


@njit(cache=True, inline="always")
def reset(t, x, cmd, dt, CP, CS, MP):
    """Zero the integrators; the current deflections become the trim ``U_0``."""
    pid_reset(t, x, cmd, CP, CS, MP)


@njit(**KERNEL_OPTIONS)
def step(t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag):
    """One sample of the cascaded PID."""
    pid_step(t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag)


@njit(**KERNEL_OPTIONS)
def step_at_point(t, x, pt, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag):
    """:func:`step` reading the loop's sample point ``pt`` of ``x`` (the same results)."""
    pid_step(t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag, pt)


class PID(ParametrisedController):
    """Cascaded PID, tuned by ``ghvppc tune``."""

    name = "pid"
    description = "cascaded PID (angle PI -> rate PI -> g_f allocation), tuned by ghvppc tune"
    params_cls = PIDParams
    state_size = N_PID_STATE
    is_ppc = False
    style = {"label": "PID", "color": "#2ca02c", "linestyle": "-.", "linewidth": 1.4}
    reset = staticmethod(reset)
    step = staticmethod(step)
    step_at_point = staticmethod(step_at_point)

    @classmethod
    def plant_defaults(cls, model: PlantParams) -> dict[str, Any]:
        """The model's actuator limits are the controller's (``limit``, ``rate_limit``)."""
        return cls.actuator_limits(model)

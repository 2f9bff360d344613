"""DSMC: the dual-loop integral sliding-mode controller on the raw errors (no PPC).

The kernel of :mod:`ghvppc.control.ismc` in its ``MODE_RAW``; parameters
:class:`ghvppc.control.params.DSMCParams` (``docs/controllers.md``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ghvppc._jit import njit
from ghvppc.control.ismc import (
    KERNEL_OPTIONS,
    MODE_RAW,
    N_ISMC_STATE,
    ismc_reset,
    ismc_step,
)
from ghvppc.control.params import DSMCParams
from ghvppc.control.protocol import ParametrisedController

if TYPE_CHECKING:
    from ghvppc.vehicle.params import PlantParams

__all__ = ["DSMC"]


@njit(**KERNEL_OPTIONS)
def reset(t, x, cmd, dt, CP, CS, MP):
    """Zero the integrators."""
    ismc_reset(MODE_RAW, t, x, cmd, CP, CS)


@njit(**KERNEL_OPTIONS)
def step(t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag):
    """One sample of the ISMC on the raw tracking errors."""
    ismc_step(MODE_RAW, t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag)


@njit(**KERNEL_OPTIONS)
def step_at_point(t, x, pt, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag):
    """:func:`step` reading the loop's sample point ``pt`` of ``x`` (the same results)."""
    ismc_step(MODE_RAW, t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag, pt)


class DSMC(ParametrisedController):
    """Dual-loop integral sliding-mode controller without a funnel."""

    name = "dsmc"
    description = "dual-loop integral sliding-mode controller on the raw errors (no PPC)"
    params_cls = DSMCParams
    state_size = N_ISMC_STATE
    is_ppc = False
    style = {"label": "DSMC", "color": "#1f77b4", "linestyle": "--", "linewidth": 1.4}
    reset = staticmethod(reset)
    step = staticmethod(step)
    step_at_point = staticmethod(step_at_point)

    @classmethod
    def plant_defaults(cls, model: PlantParams) -> dict[str, Any]:
        """The model's actuator limits are the controller's (``common.limit``, ``rate_limit``)."""
        return {"common": cls.actuator_limits(model)}

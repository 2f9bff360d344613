"""PPC: the conventional prescribed-performance controller (eq. 8 funnel, T1, no reset).

The dual-loop integral sliding-mode kernel of :mod:`ghvppc.control.ismc` in its
``MODE_CONVENTIONAL``; parameters :class:`ghvppc.control.params.PPCParams`
(``docs/controllers.md``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ghvppc._jit import njit
from ghvppc.control.ismc import (
    KERNEL_OPTIONS,
    MODE_CONVENTIONAL,
    N_ISMC_STATE,
    ismc_reset,
    ismc_step,
)
from ghvppc.control.params import PPCParams
from ghvppc.control.protocol import ParametrisedController

if TYPE_CHECKING:
    from ghvppc.vehicle.params import PlantParams

__all__ = ["PPC"]


@njit(**KERNEL_OPTIONS)
def reset(t, x, cmd, dt, CP, CS, MP):
    """Zero the integrators; start each channel's funnel at ``(t, e(t))``."""
    ismc_reset(MODE_CONVENTIONAL, t, x, cmd, CP, CS)


@njit(**KERNEL_OPTIONS)
def step(t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag):
    """One sample of the ISMC on the conventional funnel's transformed errors."""
    ismc_step(MODE_CONVENTIONAL, t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag)


@njit(**KERNEL_OPTIONS)
def step_at_point(t, x, pt, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag):
    """:func:`step` reading the loop's sample point ``pt`` of ``x`` (the same results)."""
    ismc_step(MODE_CONVENTIONAL, t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag, pt)


class PPC(ParametrisedController):
    """Conventional PPC in the same dual-loop ISMC (the paper's comparison)."""

    name = "ppc"
    description = "conventional PPC (eq. 8 funnel, T1, no reset) in the same dual-loop ISMC"
    params_cls = PPCParams
    state_size = N_ISMC_STATE
    is_ppc = True
    style = {"label": "conventional PPC", "color": "#9467bd", "linestyle": "-", "linewidth": 1.4}
    reset = staticmethod(reset)
    step = staticmethod(step)
    step_at_point = staticmethod(step_at_point)

    @classmethod
    def plant_defaults(cls, model: PlantParams) -> dict[str, Any]:
        """The model's actuator limits are the controller's (``common.limit``, ``rate_limit``)."""
        return {"common": cls.actuator_limits(model)}

"""NPPC: the novel prescribed-performance controller of the paper (AAC funnel, PCR, T2).

The dual-loop integral sliding-mode kernel of :mod:`ghvppc.control.ismc` in its
``MODE_NOVEL``; parameters :class:`ghvppc.control.params.NPPCParams`
(``docs/controllers.md``).  ``ismc_step``/``ismc_reset`` are inlined here with the
mode a constant, so numba prunes the other modes' branches before typing: only the
novel funnel compiles (the loop calls this step as a function of its own).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ghvppc._jit import njit
from ghvppc.control.ismc import (
    KERNEL_OPTIONS,
    MODE_NOVEL,
    N_ISMC_STATE,
    ismc_reset,
    ismc_step,
)
from ghvppc.control.params import NPPCParams
from ghvppc.control.protocol import ParametrisedController

if TYPE_CHECKING:
    from ghvppc.vehicle.params import PlantParams

__all__ = ["NPPC"]


@njit(**KERNEL_OPTIONS)
def reset(t, x, cmd, dt, CP, CS, MP):
    """Zero the integrators; start each channel's funnel period at ``(t, e(t))``."""
    ismc_reset(MODE_NOVEL, t, x, cmd, CP, CS)


@njit(**KERNEL_OPTIONS)
def step(t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag):
    """One sample of the ISMC on the novel funnel's transformed errors."""
    ismc_step(MODE_NOVEL, t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag)


@njit(**KERNEL_OPTIONS)
def step_at_point(t, x, pt, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag):
    """:func:`step` reading the loop's sample point ``pt`` of ``x`` (the same results)."""
    ismc_step(MODE_NOVEL, t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag, pt)


class NPPC(ParametrisedController):
    """Novel PPC in the dual-loop ISMC (the paper's controller)."""

    name = "nppc"
    description = (
        "novel PPC (AAC funnel, PCR, T2) in the dual-loop integral sliding-mode controller"
    )
    params_cls = NPPCParams
    state_size = N_ISMC_STATE
    is_ppc = True
    style = {"label": "NPPC", "color": "#d62728", "linestyle": "-", "linewidth": 1.6}
    reset = staticmethod(reset)
    step = staticmethod(step)
    step_at_point = staticmethod(step_at_point)

    @classmethod
    def plant_defaults(cls, model: PlantParams) -> dict[str, Any]:
        """The model's actuator limits are the controller's (``common.limit``, ``rate_limit``)."""
        return {"common": cls.actuator_limits(model)}

"""Closed-loop step scenarios for the controllers (tests, PID tuning, step metrics).

A thin layer over :func:`ghvppc.simulate.engine.run` (in ``simulate``: it runs the loop
and computes step metrics, which the ``control`` layer below may not): the paper's initial
condition (V0 = 4590 m/s, h0 = 33 km, alpha0 = beta0 = mu0 = 0, zero rates,
trimmed deflections), a raw step command at ``t_step`` through the 0.3 s
prefilter, RK4 at 0.005 s, :func:`~ghvppc.simulate.loop.default_health`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from ghvppc.control.diagnostics import G_SAT
from ghvppc.control.registry import get_controller
from ghvppc.metrics.step import step_metrics
from ghvppc.simulate.engine import RunSpec, run
from ghvppc.vehicle.layout import S_ALPHA
from ghvppc.vehicle.params import DisturbanceEvent, PlantParams
from ghvppc.vehicle.trim import trim

__all__ = [
    "ClosedLoopRun",
    "StepScenario",
    "V0",
    "H0",
    "alpha_at_trim_deflection",
    "holdable_step",
    "run_step",
]

V0 = 4590.0
H0 = 33000.0
FloatArray = NDArray[np.float64]


def alpha_at_trim_deflection(
    deflection_deg: float, variant: Literal["faithful", "paper"] = "faithful"
) -> float:
    """Angle of attack (deg) at which the trim elevon deflection reaches ``deflection_deg``.

    Solved with Brent's method on :func:`ghvppc.vehicle.trim.trim` at V0, h0.
    """
    from scipy.optimize import brentq

    plant = PlantParams.model_validate({"aero_variant": variant})

    def f(a_deg: float) -> float:
        tr = trim(V0, H0, math.radians(a_deg), plant=plant)
        return abs(math.degrees(tr.delta_e)) - deflection_deg

    return float(brentq(f, 0.01, 30.0, xtol=1e-10))


def holdable_step(variant: Literal["faithful", "paper"] = "faithful", spare: float = 0.25) -> float:
    """Largest alpha step (deg, 0.1-deg grid) holdable with ``spare`` elevon travel left.

    This is the one definition of the "largest holdable step"; the packaged
    ``faithful-pitch-step`` / ``faithful-pitch-shock`` scenarios use its value (a test
    checks that their command equals it).  ``alpha_s`` is the alpha at which the trim
    deflection uses ``(1 - spare)`` of the 20 deg limit (15 deg for the default); the
    step is ``alpha_s`` rounded down to the 0.1 deg grid, ``floor(10 alpha_s) / 10``.
    The reserve ``spare`` is what the transient's extra deflection draws on, so no
    further margin is taken off (an earlier version also took 20 % off ``alpha_s``,
    counting the reserve twice).  On the faithful variant ``alpha_s = 1.893 deg`` and
    the step is 1.8 deg (trim deflection 14.31 deg, 28 % of the travel to spare).
    """
    a_s = alpha_at_trim_deflection(20.0 * (1.0 - spare), variant)
    return math.floor(10.0 * a_s + 1e-9) / 10.0


@dataclass(frozen=True)
class StepScenario:
    """A step of the commanded angles from trim, with optional disturbances."""

    variant: Literal["faithful", "paper"] = "paper"
    step_deg: tuple[float, float, float] = (5.0, 0.0, 0.0)
    t_step: float = 2.0
    t_final: float = 12.0
    dt: float = 0.005
    tau_prefilter: float = 0.3
    disturbances: tuple[DisturbanceEvent, ...] = ()
    plant_overrides: dict[str, Any] = field(default_factory=dict)

    def plant(self) -> PlantParams:
        """The true plant of the scenario."""
        return PlantParams(
            aero_variant=self.variant, disturbances=self.disturbances, **self.plant_overrides
        )

    def commands(self) -> tuple[FloatArray, FloatArray]:
        """Raw command breakpoints (a step at ``t_step``)."""
        times = np.array([0.0, self.t_step - 1e-9, self.t_step])
        values = np.zeros((3, 3))
        values[2, :] = np.radians(self.step_deg)
        return times, values

    def initial_state(self) -> FloatArray:
        """Trimmed state at V0, h0, alpha = beta = mu = 0, zero rates."""
        tr = trim(V0, H0, 0.0, plant=self.plant().nominal())
        return tr.state(V0, H0, 0.0)


@dataclass(frozen=True)
class ClosedLoopRun:
    """Saved samples of one closed-loop run (every step)."""

    t: FloatArray
    x: FloatArray
    cmd: FloatArray
    cmd_dot: FloatArray
    u: FloatArray
    diag: FloatArray
    termination: str

    @property
    def saturated(self) -> NDArray[np.bool_]:
        """Per sample: any surface command clipped or rate-limited."""
        return np.asarray(self.diag[:, G_SAT : G_SAT + 3].max(axis=1) > 0.5)

    def saturation_time(self, dt: float) -> tuple[float, float]:
        """``(total, longest continuous)`` saturated time, s."""
        s = self.saturated
        total = float(s.sum()) * dt
        longest = run = 0
        for v in s:
            run = run + 1 if v else 0
            longest = max(longest, run)
        return total, longest * dt


def run_step(
    controller: str,
    scenario: StepScenario,
    overrides: dict[str, Any] | None = None,
    params: Any = None,
) -> ClosedLoopRun:
    """Run a registry controller on a step scenario with the compiled loop.

    Parameters
    ----------
    controller : str
        Registry name.
    scenario : StepScenario
        The scenario.
    overrides : dict, optional
        Parameter overrides (nested dicts) on the defaults.
    params : parameter object, optional
        A complete parameter object instead of ``overrides``.
    """
    cls = get_controller(controller)
    law = cls(params) if params is not None else cls(**(overrides or {}))
    ct, cv = scenario.commands()
    spec = RunSpec(
        plant=scenario.plant(),
        x0=scenario.initial_state(),
        t_final=scenario.t_final,
        cmd_times=ct,
        cmd_values=cv,
        controller=cls,
        controller_params=law.pack(),
        controller_state_size=cls.state_size,
        dt=scenario.dt,
        integrator="rk4",
        tau_prefilter=scenario.tau_prefilter,
        is_ppc=cls.is_ppc,
    )
    res = run(spec)
    return ClosedLoopRun(res.t, res.x, res.cmd, res.cmd_dot, res.u, res.diag, res.termination)


def step_response(run: ClosedLoopRun, scenario: StepScenario, channel: int = 0) -> dict[str, Any]:
    """Step metrics of ``channel`` (:func:`ghvppc.metrics.step.step_metrics`, 2 % band)."""
    amp = math.radians(scenario.step_deg[channel])
    return step_metrics(
        run.t,
        run.x[:, S_ALPHA + channel],
        run.cmd[:, channel],
        t_step=scenario.t_step,
        amplitude=amp,
    )

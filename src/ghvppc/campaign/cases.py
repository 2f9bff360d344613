"""What one campaign run simulates: a base case plus one draw of the dispersions.

A *case* turns the draw of run ``i`` into one :class:`~ghvppc.simulate.engine.RunSpec`
per controller and computes the metrics of a finished run.  Cases are plain
picklable objects (they travel to worker processes and Dask workers):

* :class:`ScenarioCase` -- a scenario of :mod:`ghvppc.scenarios` with the
  dispersed keys overridden (the normal case);
* :class:`FixedGainCase` -- a self-contained trimmed flight condition closed by
  a fixed-gain LQR (controller ``fixed``); no scenario or controller package
  needed.  Used by the tests and benchmarks; it also supports injected faults
  (a run that raises, returns NaN, or kills its worker process) to exercise the
  failure handling.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from ghvppc.campaign.dispersions import (
    SHOCK_AMPLITUDE_KEY,
    DispersionSet,
    check_keys,
    check_support,
)
from ghvppc.control.builtin.fixed import FixedGain
from ghvppc.control.fixed import FIXED_PARAMS
from ghvppc.scenarios.loader import apply_overrides, load_scenario
from ghvppc.simulate.engine import RunSpec
from ghvppc.vehicle.layout import S_ALPHA

__all__ = ["Case", "FixedGainCase", "ScenarioCase"]

#: dotted-key prefixes that change the true plant only (never the nominal model)
_TRUE_PLANT_KEYS = ("plant.uncertainty.", "plant.disturbances.")


class Case(Protocol):
    """Interface of a campaign case.

    Optional: ``record = "summary"`` (a class attribute) when ``metrics`` reads only
    what the loop's summary record keeps (``t``, ``x``, ``cmd``, ``flags``, ``mach``
    and the :data:`~ghvppc.simulate.loop.SUMMARY_DIAG` columns of ``diag``; not
    ``u`` or ``cmd_dot``): the runs then record 288 instead of 528 bytes a sample
    (:func:`ghvppc.campaign.worker.case_record`).  Without it a case gets the full
    record.
    """

    label: str
    controllers_default: tuple[str, ...]

    def build(self, controller: str, draw: Mapping[str, float], run: int) -> RunSpec:
        """Run ``run`` of ``controller`` with the dispersed values ``draw`` applied."""
        ...

    def metrics(self, result: Any, spec: RunSpec) -> dict[str, Any]:
        """Metrics of a finished run (flat JSON-compatible dict)."""
        ...

    def describe(self) -> dict[str, Any]:
        """Plain data identifying the case (recorded in the manifest)."""
        ...

    def timing(self) -> tuple[float, float, int, int]:
        """Nominal ``(t0, dt, n_steps, decimation)`` of a run (for the series grid)."""
        ...


def _generic_metrics(result: Any) -> dict[str, Any]:
    """``compute_metrics(result)``, compiled (:mod:`ghvppc.campaign.fastmetrics`)."""
    from ghvppc.campaign.fastmetrics import run_metrics

    return run_metrics(result)


# ----------------------------------------------------------------------------- scenarios
@dataclass
class ScenarioCase:
    """A packaged or user scenario, dispersed.

    Parameters
    ----------
    scenario : Scenario
        The validated base scenario (user overrides already applied).
    dispersions : DispersionSet
        What is drawn per run.
    sweep_value : float, optional
        Shock amplitude of a sweep scenario (default: its first amplitude).

    Notes
    -----
    Unless ``dispersions.keep_scenario_random`` is set, the scenario's own
    seeded structural deviation is switched off
    (``random_uncertainty.structural_spread = 0``): the dispersions are then the
    only random input.  Every dispersed key is checked against the scenario at
    construction (:class:`~ghvppc.campaign.dispersions.DispersionError`).
    """

    scenario: Any
    dispersions: DispersionSet
    sweep_value: float | None = None
    label: str = ""
    #: the metrics are the compiled ones (:meth:`metrics`): the summary record suffices
    record: ClassVar[str] = "summary"
    controllers_default: tuple[str, ...] = ()
    _base: dict[str, Any] = field(default_factory=dict, repr=False)
    _specs: dict[str, RunSpec] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        sc = self.scenario
        if not self.dispersions.keep_scenario_random and (
            sc.random_uncertainty.structural_spread != 0.0
        ):
            sc = load_scenario(sc, {"random_uncertainty.structural_spread": 0.0})
        if sc.shock is not None and self.sweep_value is None:
            self.sweep_value = float(sc.shock.amplitudes[0])
        if sc.shock is None and self.sweep_value is not None:
            raise ValueError(f"scenario {sc.name!r} has no shock sweep; sweep_value must be None")
        self.scenario = sc
        base = sc.model_dump(mode="json")
        if sc.shock is not None:
            base["shock"]["amplitudes"] = [self.sweep_value]
        check_keys(self.dispersions, base)
        check_support(self.dispersions, base, lambda ov: load_scenario(sc, ov))
        self._base = base
        self.label = self.label or sc.name
        self.controllers_default = tuple(sc.controllers)

    def split(self, draw: Mapping[str, float]) -> tuple[dict[str, float], float | None]:
        """Scenario overrides and the sweep value of one draw."""
        ov = self.dispersions.overrides(draw, self._base)
        sweep = self.sweep_value
        if SHOCK_AMPLITUDE_KEY in ov:
            sweep = float(ov.pop(SHOCK_AMPLITUDE_KEY))
        return ov, sweep

    def scenario_for(self, draw: Mapping[str, float]) -> tuple[Any, float | None]:
        """The validated scenario of one draw and its sweep value."""
        ov, sweep = self.split(draw)
        return (load_scenario(self.scenario, ov) if ov else self.scenario), sweep

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_specs"] = {}  # a per-process cache; workers rebuild it
        return state

    def build(self, controller: str, draw: Mapping[str, float], run: int = 0) -> RunSpec:
        """:func:`ghvppc.simulate.api.build_run_spec` of the drawn scenario.

        A draw that only changes the *true* plant (keys under ``plant.uncertainty``
        or ``plant.disturbances``, the sweep value unchanged) cannot change what
        is built on the nominal model -- the trim, the controller, the commands,
        the health limits (:meth:`PlantParams.nominal` drops both) -- so those come
        from the base scenario's spec (built once per compiled controller, whose
        object holds parameters only; a Python controller is built per run) and only the
        plant is validated and replaced: the same :class:`RunSpec` for ~0.2 ms
        instead of ~2 ms.  ``attrs`` then describe the base scenario (a campaign
        records the draw in the row).  Any other draw, or a plant the validation
        rejects (the error row keeps the scenario's own message), takes the full
        path.
        """
        from ghvppc.simulate.api import build_run_spec

        ov, sweep = self.split(draw)
        if ov and sweep == self.sweep_value and all(k.startswith(_TRUE_PLANT_KEYS) for k in ov):
            spec = self._plant_only(controller, ov, sweep)
            if spec is not None:
                return spec
        sc = load_scenario(self.scenario, ov) if ov else self.scenario
        return build_run_spec(sc, controller, sweep)

    def base_spec(self, controller: str) -> RunSpec:
        """The undispersed scenario's spec for ``controller`` (built once, then cached).

        The campaign command builds it to check the controller before any run; the
        draws that change the true plant only reuse it (:meth:`build`).  Not to be
        modified: :meth:`build` copies what a run may change.
        """
        from ghvppc.simulate.api import build_run_spec

        base = self._specs.get(controller)
        if base is None:
            base = build_run_spec(self.scenario, controller, self.sweep_value)
            self._specs[controller] = base
        return base

    def _plant_only(
        self, controller: str, ov: Mapping[str, float], sweep: float | None
    ) -> RunSpec | None:
        """The spec of a draw that changes the true plant only (None: use the full path)."""
        from ghvppc.simulate.api import true_plant
        from ghvppc.simulate.engine import python_part
        from ghvppc.vehicle.params import PlantParams

        try:
            data = apply_overrides({"plant": self._base["plant"]}, ov, share=True)
            plant = PlantParams.model_validate(data["plant"])
        except Exception:  # the full path reports it as the scenario would
            return None
        base = self.base_spec(controller)
        if python_part(base) is not None:
            return None  # a Python controller may keep state: build it fresh for every run
        sc = self.scenario.model_copy(update={"plant": plant})
        return base.with_plant(true_plant(sc, sweep))  # the rest validated with the base

    def metrics(self, result: Any, spec: RunSpec) -> dict[str, Any]:
        """The scenario's metrics: ``ScenarioResult.metrics()``, the same numbers, compiled.

        :mod:`ghvppc.campaign.fastmetrics` computes what
        :func:`ghvppc.simulate.api.run_metrics` does (the step of the scenario's
        first command step, its actuator limits), bit for bit.
        """
        import json

        from ghvppc.campaign.fastmetrics import run_metrics

        info = json.loads(spec.attrs.get("scenario_info", "{}"))
        kw: dict[str, Any] = {}
        if info.get("step_channel") is not None:
            kw["step"] = (info["step_channel"], float(info["step_time"]),
                          math.radians(float(info["step_size_deg"])))  # fmt: skip
        if info.get("actuator_limit_deg") is not None:
            kw["amplitude_limit"] = math.radians(float(info["actuator_limit_deg"]))
        if info.get("actuator_rate_limit") is not None:
            kw["rate_limit"] = float(info["actuator_rate_limit"])
        return run_metrics(result, **kw)

    def describe(self) -> dict[str, Any]:
        """Scenario (full data) and sweep value."""
        return {
            "type": "scenario",
            "scenario": self.scenario.model_dump(mode="json"),
            "sweep_value": self.sweep_value,
        }

    def timing(self) -> tuple[float, float, int, int]:
        """Nominal ``(t0, dt, n_steps, decimation)`` of a run."""
        sc = self.scenario
        return 0.0, float(sc.dt), int(round(sc.duration / sc.dt)), int(sc.output_decimation)


# ----------------------------------------------------------------------------- synthetic
FaultKind = Literal["raise", "nan", "exit"]


@dataclass
class FixedGainCase:
    """A trimmed flight condition closed by a fixed LQR gain (self-contained).

    The base data are ``{"plant": PlantParams dump, "initial": {"alpha_deg":
    ...}, "duration": ...}``; dispersions address them with dotted keys, e.g.
    ``plant.uncertainty.mass.constant`` or ``plant.disturbances.0.amplitude``.

    Parameters
    ----------
    plant : PlantParams, optional
        Base true plant (default: faithful aero, no uncertainty).
    dispersions : DispersionSet, optional
        What is drawn per run (default: nothing).
    duration : float
        Final time, s.
    alpha_deg : float
        Trim angle of attack and constant command, deg.
    decimation : int
        Result decimation.
    gains : dict, optional
        ``{controller name: gain scale}`` (default ``{"fixed": 1.0}``): each
        name is the LQR gain times the scale, so several "controllers" can be
        compared on the same draws.
    faults : dict, optional
        ``{run index: "raise" | "nan" | "exit"}``: make that run raise in
        ``build``, produce a non-finite control, or kill the worker process
        (``os._exit``) -- for testing the failure handling.
    sleep : float
        Extra seconds per build (tests of interruption need slow runs).
    """

    plant: Any = None
    dispersions: DispersionSet | None = None
    duration: float = 2.0
    alpha_deg: float = 1.0
    decimation: int = 1
    gains: dict[str, float] = field(default_factory=lambda: {"fixed": 1.0})
    faults: dict[int, FaultKind] = field(default_factory=dict)
    sleep: float = 0.0
    label: str = "fixed-gain"
    controllers_default: tuple[str, ...] = ()
    #: the metrics are the compiled ones (:meth:`metrics`): the summary record suffices
    record: ClassVar[str] = "summary"
    _base: dict[str, Any] = field(default_factory=dict, repr=False)
    _cache: dict[str, Any] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        from ghvppc.campaign.dispersions import DispersionSet as _DS
        from ghvppc.vehicle.params import PlantParams

        if self.plant is None:
            self.plant = PlantParams.model_validate({})
        if self.dispersions is None:
            self.dispersions = _DS.model_validate({"name": "none"})
        self.controllers_default = tuple(self.gains)
        self._base = {
            "plant": self.plant.model_dump(mode="json"),
            "initial": {"alpha_deg": float(self.alpha_deg)},
            "duration": float(self.duration),
        }
        check_keys(self.dispersions, self._base)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_cache"] = {}
        return state

    def _controller(self, alpha_deg: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Trimmed state and packed LQR controller at ``alpha_deg`` (cached)."""
        key = f"{alpha_deg!r}"
        if key not in self._cache:
            from scipy.linalg import solve_continuous_are

            from ghvppc.control.fixed import pack_fixed
            from ghvppc.vehicle.linearize import jacobians
            from ghvppc.vehicle.trim import trim

            nominal = self.plant.nominal()
            a0 = math.radians(alpha_deg)
            tr = trim(4590.0, 33000.0, a0, plant=nominal)
            x0 = tr.state(4590.0, 33000.0, a0)
            A, B = jacobians(x0, nominal)
            idx = [6, 7, 8, 9, 10, 11]
            a = A[np.ix_(idx, idx)]
            b = B[idx, :]
            Q = np.diag([1 / math.radians(0.5) ** 2] * 2 + [1 / math.radians(1.0) ** 2]
                        + [1 / 0.2**2] * 3)  # fmt: skip
            R = np.eye(3) / math.radians(5.0) ** 2
            S = solve_continuous_are(a, b, Q, R)
            K = np.linalg.solve(R, b.T @ S)
            self._cache[key] = (x0, pack_fixed(tr.deflections, -K))
        x0, cp = self._cache[key]
        return x0.copy(), cp.copy()

    def data_for(self, draw: Mapping[str, float]) -> dict[str, Any]:
        """The base data with the draw applied."""
        assert self.dispersions is not None
        # the keys exist (check_keys at construction); the values are numbers
        return apply_overrides(self._base, self.dispersions.overrides(draw, self._base))

    def build(self, controller: str, draw: Mapping[str, float], run: int = 0) -> RunSpec:
        """The run of a fixed-gain controller (a name of ``gains``)."""
        from ghvppc.vehicle.params import PlantParams

        if controller not in self.gains:
            raise ValueError(
                f"unknown controller {controller!r} (this case has {', '.join(self.gains)})"
            )
        if self.sleep > 0.0:
            import time

            time.sleep(self.sleep)
        fault = self.faults.get(int(run))
        if fault == "raise":
            raise RuntimeError(f"injected fault in run {run}")
        if fault == "exit":
            os._exit(13)
        data = self.data_for(draw)
        plant = PlantParams.model_validate(data["plant"])
        alpha = float(data["initial"]["alpha_deg"])
        x0, cp = self._controller(alpha)
        gains = FIXED_PARAMS.slice("gains")
        cp[gains] *= float(self.gains[controller])
        if fault == "nan":
            cp[gains] = math.nan
        ct = np.array([0.0, 1.0])
        cv = np.zeros((2, 3))
        cv[:, 0] = x0[S_ALPHA]
        return RunSpec(plant=plant, x0=x0, t_final=float(data["duration"]), cmd_times=ct,
                       cmd_values=cv, controller=FixedGain, controller_params=cp,
                       controller_state_size=1, decimation=self.decimation,
                       model_plant=self.plant.nominal(),
                       attrs={"scenario": self.label, "controller": controller})  # fmt: skip

    def metrics(self, result: Any, spec: RunSpec) -> dict[str, Any]:
        """:func:`ghvppc.metrics.compute_metrics` of the result."""
        return _generic_metrics(result)

    def timing(self) -> tuple[float, float, int, int]:
        """Nominal ``(t0, dt, n_steps, decimation)`` of a run."""
        return 0.0, 0.005, int(round(self.duration / 0.005)), int(self.decimation)

    def describe(self) -> dict[str, Any]:
        """Base data, decimation and injected faults."""
        return {
            "type": "fixed-gain",
            "base": self._base,
            "decimation": self.decimation,
            "gains": dict(self.gains),
            "faults": {str(k): v for k, v in sorted(self.faults.items())},
        }

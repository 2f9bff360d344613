"""Public entry point: ``simulate(scenario, controller, **overrides)``.

A scenario (packaged name, TOML path, raw dict or :class:`Scenario`) plus a
controller name become a :class:`~ghvppc.simulate.engine.RunSpec`
(:func:`build_run_spec`): seeded random structural deviation added to the
plant's uncertainty, the swept shock (if any) appended to its disturbances,
the initial state trimmed on the nominal model, the command table converted to
radians, the controller built on the nominal model.  :func:`simulate` runs it
and returns a :class:`ScenarioResult` (a :class:`SimulationResult` with
``metrics()``).
"""

from __future__ import annotations

import json
import logging
import math
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ghvppc.results.result import SimulationResult
from ghvppc.scenarios.config import Scenario, sweep_label
from ghvppc.scenarios.controllers import BuiltController, ControllerError, build_controller
from ghvppc.scenarios.loader import ScenarioError, load_scenario
from ghvppc.simulate.engine import RunSpec
from ghvppc.vehicle.params import Perturbation, PlantParams, Uncertainty

__all__ = [
    "ScenarioResult",
    "build_run_spec",
    "initial_state",
    "resolve_scenario",
    "scenario_info",
    "simulate",
    "tracking_attrs",
    "true_plant",
]

log = logging.getLogger(__name__)

ScenarioRef = str | Path | Scenario | Mapping[str, Any]
_STRUCTURAL = ("mass", "Jx", "Jy", "Jz")


@dataclass(frozen=True)
class ScenarioResult(SimulationResult):
    """A :class:`SimulationResult` that knows its scenario (for :meth:`metrics`).

    Attributes
    ----------
    info : dict
        :func:`scenario_info` of the run (what the metrics need to know).
    """

    info: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def wrap(cls, result: SimulationResult, info: Mapping[str, Any]) -> ScenarioResult:
        """Attach ``info`` to a plain :class:`SimulationResult`."""
        # stored values: a deferred series (``qbar``) stays deferred
        kw = {f.name: result.stored(f.name) for f in fields(SimulationResult)}
        return cls(**kw, info=dict(info))

    def metrics(self, **kwargs: Any) -> dict[str, Any]:
        """Performance metrics (:func:`ghvppc.metrics.compute_metrics`, see :func:`run_metrics`)."""
        return run_metrics(self, self.info, **kwargs)

    @property
    def tracked(self) -> bool:
        """True when the run completed *and* tracked its command (:attr:`metrics` ``tracked``).

        ``completed`` only says the integrator reached the final time; the tolerance
        is :func:`ghvppc.metrics.tracking_criterion` (``docs/metrics.md``).
        """
        return bool(self.metrics().get("tracked", False))

    def to_xarray(self) -> Any:
        """As :meth:`SimulationResult.to_xarray`, plus the tracked status.

        Extra attributes: ``tracked`` ("yes"/"no"), ``tracked_reason`` and
        ``tracking_criterion``.
        """
        ds = super().to_xarray()
        ds.attrs.update(tracking_attrs(run_metrics(ds, self.info)))
        return ds


def tracking_attrs(metrics: Mapping[str, Any]) -> dict[str, str]:
    """netCDF attributes of the tracked status from a run's metrics."""
    from ghvppc.metrics import tracking_criterion

    return {
        "tracked": "yes" if metrics.get("tracked") else "no",
        "tracked_reason": str(metrics.get("tracked_reason") or ""),
        "tracking_criterion": tracking_criterion(),
    }


def run_metrics(result_or_dataset: Any, info: Mapping[str, Any], **kwargs: Any) -> dict[str, Any]:
    """Call :func:`ghvppc.metrics.compute_metrics` with what it needs from ``info``.

    ``info`` is :func:`scenario_info` of the run: the first command step
    becomes ``step=(channel, time, amplitude rad)`` and the actuator limits are
    passed on.  Extra keyword arguments (``t_window=``, ``bounds=``) are
    forwarded.
    """
    from ghvppc.metrics import compute_metrics

    kw: dict[str, Any] = {}
    if info.get("step_channel") is not None:
        kw["step"] = (
            info["step_channel"],
            float(info["step_time"]),
            math.radians(float(info["step_size_deg"])),
        )
    if info.get("actuator_limit_deg") is not None:
        kw["amplitude_limit"] = math.radians(float(info["actuator_limit_deg"]))
    if info.get("actuator_rate_limit") is not None:
        kw["rate_limit"] = float(info["actuator_rate_limit"])
    kw.update(kwargs)
    return dict(compute_metrics(result_or_dataset, **kw))


# ----------------------------------------------------------------------------- building
def _normalise_overrides(
    overrides: Mapping[str, Any] | None, kwargs: Mapping[str, Any]
) -> dict[str, Any]:
    out: dict[str, Any] = dict(overrides or {})
    for key, value in kwargs.items():
        out[key.replace("__", ".")] = value
    return out


def resolve_scenario(scenario: ScenarioRef, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Load/validate ``scenario`` with dotted-key ``overrides`` (see :func:`load_scenario`)."""
    return load_scenario(scenario, overrides or None)


def structural_draws(scenario: Scenario) -> dict[str, float]:
    """The seeded random structural deviations ``{mass, Jx, Jy, Jz: spread * r}``."""
    spread = scenario.random_uncertainty.structural_spread
    if spread == 0.0:
        return {}
    rng = np.random.default_rng(scenario.seed)
    drawn = Uncertainty.random_structural(rng, spread=spread, aero_amplitude=0.0)
    return {k: float(getattr(drawn, k).constant) for k in _STRUCTURAL}


def true_plant(scenario: Scenario, sweep_value: float | None = None) -> PlantParams:
    """The true plant of one run: random structural deviation and swept shock included."""
    plant = scenario.plant
    draws = structural_draws(scenario)
    if draws:
        unc = plant.uncertainty
        upd: dict[str, Perturbation] = {}
        for k, d in draws.items():
            pert: Perturbation = getattr(unc, k)
            upd[k] = pert.model_copy(update={"constant": pert.constant + d})
        plant = plant.model_copy(update={"uncertainty": unc.model_copy(update=upd)})
    if scenario.shock is not None:
        if sweep_value is None:
            values = ", ".join(f"{v:g}" for v in scenario.shock.amplitudes)
            raise ScenarioError(
                f"scenario {scenario.name!r} is a shock sweep: give sweep_value "
                f"(shock amplitude, e.g. one of {values})"
            )
        if not math.isfinite(sweep_value):
            raise ScenarioError(f"sweep_value must be finite, got {sweep_value}")
        event = scenario.shock.event(sweep_value)
        plant = plant.model_copy(update={"disturbances": (*plant.disturbances, event)})
    elif sweep_value is not None:
        raise ScenarioError(
            f"scenario {scenario.name!r} has no shock sweep; sweep_value must be None"
        )
    return plant


def initial_state(scenario: Scenario) -> NDArray[np.float64]:
    """Initial state: the initial condition trimmed on the nominal model."""
    from ghvppc.vehicle.layout import (
        N_STATE,
        S_ALPHA,
        S_BETA,
        S_CHI,
        S_GAMMA,
        S_H,
        S_MU,
        S_P,
        S_Q,
        S_R,
        S_V,
    )
    from ghvppc.vehicle.trim import trim

    ic = scenario.initial
    alpha, beta, mu = (math.radians(v) for v in (ic.alpha_deg, ic.beta_deg, ic.mu_deg))
    gamma = math.radians(ic.gamma_deg)
    if ic.trim:
        tr = trim(ic.V, ic.h, alpha, beta, mu, plant=scenario.plant.nominal())
        if not tr.within_limits or float(np.max(np.abs(tr.residual))) > 1e-8:
            raise ScenarioError(
                f"scenario {scenario.name!r}: the initial condition cannot be trimmed within "
                f"+-{scenario.plant.actuators.limit_deg:g} deg (trim deflections "
                f"{np.round(np.degrees(tr.deflections), 2).tolist()} deg)"
            )
        x0 = tr.state(ic.V, ic.h, alpha, beta, mu, gamma)
    else:
        x0 = np.zeros(N_STATE)
        x0[[S_V, S_GAMMA, S_H, S_ALPHA, S_BETA, S_MU]] = ic.V, gamma, ic.h, alpha, beta, mu
    x0[S_CHI] = math.radians(ic.chi_deg)
    x0[S_P], x0[S_Q], x0[S_R] = ic.p, ic.q, ic.r
    return x0


def scenario_info(
    scenario: Scenario, controller: str, sweep_value: float | None, is_ppc: bool
) -> dict[str, Any]:
    """What the metrics need to know about a run (plain data).

    Keys: ``scenario``, ``family``, ``kind``, ``controller``, ``is_ppc``,
    ``duration``, ``dt``, ``steps`` (list of ``{channel, time, size_deg}``),
    ``step_time`` / ``step_channel`` / ``step_size_deg`` (first step, or None),
    ``shock`` (``{channel, t0, duration, amplitude}`` or None), ``sweep_value``,
    ``actuator_limit_deg``, ``actuator_rate_limit``, ``prefilter_tau``.
    """
    steps = [
        {"channel": ch, "time": t, "size_deg": size} for ch, t, size in scenario.commands.steps()
    ]
    first = steps[0] if steps else None
    shock = None
    if scenario.shock is not None and sweep_value is not None:
        shock = {
            "channel": scenario.shock.channel,
            "kind": scenario.shock.kind,
            "t0": scenario.shock.t0,
            "duration": scenario.shock.duration,
            "amplitude": float(sweep_value),
        }
    return {
        "scenario": scenario.name,
        "family": scenario.family,
        "kind": scenario.kind,
        "controller": controller,
        "is_ppc": bool(is_ppc),
        "duration": scenario.duration,
        "dt": scenario.dt,
        "steps": steps,
        "step_time": first["time"] if first else None,
        "step_channel": first["channel"] if first else None,
        "step_size_deg": first["size_deg"] if first else None,
        "shock": shock,
        "sweep_value": sweep_value,
        "sweep_label": sweep_label(sweep_value),
        "actuator_limit_deg": scenario.plant.actuators.limit_deg,
        "actuator_rate_limit": scenario.plant.actuators.rate_limit,
        "prefilter_tau": scenario.prefilter_tau,
    }


def _health(scenario: Scenario) -> NDArray[np.float64]:
    from ghvppc.simulate.loop import default_health

    return default_health(**scenario.health.model_dump())


def _spec_of(built: BuiltController) -> dict[str, str]:
    """``{"spec": ...}`` of a third-party controller loaded from a spec (provenance)."""
    from ghvppc.control.registry import BUILTIN

    ref = getattr(built.controller, "ref", None)
    return {"spec": ref} if ref and ref not in BUILTIN else {}


def build_run_spec(
    scenario: ScenarioRef,
    controller: str | Any = None,
    sweep_value: float | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> RunSpec:
    """Everything one run of ``scenario`` with ``controller`` needs.

    Parameters
    ----------
    scenario : str, Path, Scenario or mapping
        Packaged name, TOML file, raw data or validated scenario.
    controller : str or object, optional
        Controller name, entry-point name, spec (``file.py:Name``, ``module:Name``) or a
        controller object (``docs/extending.md``); default the scenario's first.
    sweep_value : float, optional
        Shock amplitude of a sweep scenario (required for those).
    overrides : mapping, optional
        Dotted-key scenario overrides.

    Returns
    -------
    RunSpec
        With ``attrs`` carrying scenario, controller, parameters (JSON), seed,
        package version, sweep value, and ``attrs["scenario_info"]``.
    """
    sc = resolve_scenario(scenario, overrides)
    ref = sc.controllers[0] if controller is None else controller
    key = _spec_key(sc, ref, sweep_value)
    if key is None:
        return _build_run_spec(sc, ref, sweep_value)
    hit = _SPECS.get(key)
    if hit is not None and hit[0] is sc:
        _SPECS.move_to_end(key)
        return _private_copy(hit[1])
    spec = _build_run_spec(sc, ref, sweep_value)
    if _cacheable(spec):
        _SPECS[key] = (sc, _private_copy(spec))
        while len(_SPECS) > _SPEC_CACHE_SIZE:
            _SPECS.popitem(last=False)
    return spec


#: run specs of built-in controllers (and ``lqr``) on a validated scenario, keyed on the
#: scenario object (the entry keeps it alive, so its id is not reused), the controller
#: name and the sweep value: every part is a function of those (frozen configs, seeded
#: draws, trim, controller packing, the LQR's linearisation and Riccati solution), and
#: rebuilding it cost ~1.3-2.6 ms of CPU per call (4-7 % of a compiled 100 s run), ~8 ms
#: for ``lqr``.  A packaged name resolves to one cached Scenario object
#: (``scenarios.loader``), so repeated ``simulate("name", "nppc")`` calls hit; a
#: scenario with overrides is a new object every time and misses.
_SPECS: OrderedDict[tuple[Any, ...], tuple[Scenario, RunSpec]] = OrderedDict()
_SPEC_CACHE_SIZE = 32


def _spec_key(sc: Scenario, ref: Any, sweep_value: float | None) -> tuple[Any, ...] | None:
    """Cache key of a run spec, None when not cacheable: a controller given as an object,
    spec or entry point (its construction may depend on more than the name)."""
    from ghvppc.control.registry import BUILTIN

    if not isinstance(ref, str) or (ref not in BUILTIN and ref != "lqr"):
        return None
    # the type and repr tell 0.0 from -0.0 and 5 from 5.0 (both reach the attrs)
    return (id(sc), ref, type(sweep_value).__name__, repr(sweep_value))


def _private_copy(spec: RunSpec) -> RunSpec:
    """:meth:`RunSpec.owned_copy`, with a fixed-gain law (``lqr``) copied too.

    The built-in controllers' objects are frozen parameter holders, shared between the
    cached spec and its copies; a :class:`~ghvppc.control.builtin.fixed.FixedGain`
    hands out its own packed gain array (``pack()``), which a caller could change in
    place, so each copy gets its own law (the same class, name and packed values).
    """
    from dataclasses import replace

    from ghvppc.control.builtin.fixed import FixedGain
    from ghvppc.control.registry import LoadedController

    ctl = spec.controller
    if isinstance(ctl, LoadedController) and isinstance(ctl.obj, FixedGain):
        law = FixedGain.from_packed(ctl.obj.pack(), name=ctl.obj.name)
        return spec.owned_copy(controller=replace(ctl, obj=law, options=dict(ctl.options)))
    return spec.owned_copy()


def _cacheable(spec: RunSpec) -> bool:
    ctl = spec.controller
    return getattr(ctl, "compiled", False) and spec.python_controller is None


def _build_run_spec(sc: Scenario, ref: Any, sweep_value: float | None) -> RunSpec:
    from ghvppc import __version__

    plant = true_plant(sc, sweep_value)
    model = sc.plant.nominal()
    x0 = initial_state(sc)
    over = sc.controller_params.get(ref) if isinstance(ref, str) else None
    built: BuiltController = build_controller(ref, model, x0, overrides=over)
    name = built.name
    cmd_times, cmd_values = sc.commands.table()
    info = scenario_info(sc, name, sweep_value, built.is_ppc)
    parameters = {
        "scenario": sc.model_dump(mode="json"),
        "controller": {"name": name, **_spec_of(built), **built.settings},
        "sweep_value": sweep_value,
        "structural_draws": structural_draws(sc),
    }
    attrs: dict[str, Any] = {
        "scenario": sc.name,
        "scenario_family": sc.family,
        "scenario_kind": sc.kind,
        "controller": name,
        "seed": sc.seed,
        "sweep_value": "" if sweep_value is None else float(sweep_value),
        "aero_variant": sc.plant.aero_variant,
        "package_version": __version__,
        "parameters": json.dumps(parameters, sort_keys=True),
        "scenario_info": json.dumps(info, sort_keys=True),
    }
    return RunSpec(
        plant=plant,
        x0=x0,
        t_final=sc.duration,
        cmd_times=cmd_times,
        cmd_values=cmd_values,
        controller=built.controller,
        controller_params=built.params,
        controller_state_size=built.state_size,
        model_plant=model,
        dt=sc.dt,
        integrator=sc.integrator,
        tau_prefilter=sc.prefilter_tau,
        health=_health(sc),
        decimation=sc.output_decimation,
        is_ppc=built.is_ppc,
        attrs=attrs,
    )


def run_spec(spec: RunSpec) -> ScenarioResult:
    """Run a spec from :func:`build_run_spec` and attach its scenario info."""
    from ghvppc.simulate.engine import run

    result = run(spec)
    info = json.loads(spec.attrs.get("scenario_info", "{}"))
    if not result.completed:
        log.warning(
            "%s / %s stopped at t = %.3f s: %s",
            spec.attrs.get("scenario"),
            spec.attrs.get("controller"),
            result.termination_time,
            result.termination,
        )
    return ScenarioResult.wrap(result, info)


def simulate(
    scenario: ScenarioRef,
    controller: str | Any = None,
    *,
    sweep_value: float | None = None,
    overrides: Mapping[str, Any] | None = None,
    **kwargs: Any,
) -> ScenarioResult:
    """Run one scenario with one controller.

    Parameters
    ----------
    scenario : str, Path, Scenario or mapping
        Packaged name (``"paper-pitch-step"``), TOML path, raw dict or
        :class:`Scenario`.
    controller : str or object, optional
        ``nppc``, ``ppc``, ``dsmc``, ``pid`` (or ``lqr``), an entry-point name, a spec
        ``path/to/file.py:Name`` / ``package.module:Name``, or a controller instance
        (compiled or Python, ``docs/extending.md``); default the scenario's first.
    sweep_value : float, optional
        Shock amplitude (N m) for a sweep scenario.
    overrides : mapping, optional
        Dotted-key overrides, ``{"plant.uncertainty.mass.constant": 0.1}``.
    **kwargs
        More overrides with ``__`` for dots: ``duration=20``,
        ``plant__uncertainty__mass__constant=0.1``.

    Returns
    -------
    ScenarioResult
        ``.to_xarray()``, ``.save(path)``, ``.metrics()``.

    Examples
    --------
    >>> import ghvppc
    >>> res = ghvppc.simulate("paper-pitch-step", "nppc", duration=5)  # doctest: +SKIP
    >>> res.to_xarray()["e_alpha"].attrs["units"]  # doctest: +SKIP
    'rad'
    """
    ov = _normalise_overrides(overrides, kwargs)
    # a cold start compiles the plant's step in a second process while this one
    # trims and compiles the controller (nothing happens with a warm cache)
    from ghvppc.simulate.precompile import start

    start()
    spec = build_run_spec(scenario, controller, sweep_value, ov)
    return run_spec(spec)


__all__ += ["ControllerError", "ScenarioError", "run_metrics", "run_spec", "structural_draws"]

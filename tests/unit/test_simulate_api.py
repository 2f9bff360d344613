"""The public simulate() API and build_run_spec()."""

from __future__ import annotations

import json

import numpy as np
import pytest

import ghvppc
from ghvppc.scenarios.loader import ScenarioError
from ghvppc.simulate.api import ScenarioResult, build_run_spec, simulate, structural_draws

REQUIRED = (
    "V gamma chi h x y alpha beta mu p q r alpha_cmd beta_cmd mu_cmd e_alpha e_beta e_mu "
    "delta_e delta_a delta_r delta_e_cmd delta_a_cmd delta_r_cmd mach qbar"
).split()
PPC_VARS = [f"{g}_{c}" for g in ("rho_lower", "rho_upper", "eps", "pcr_reset") for c in
            ("alpha", "beta", "mu")]  # fmt: skip


@pytest.mark.parametrize("controller", ["nppc", "ppc", "dsmc", "pid"])
def test_simulate_returns_result_with_required_variables(controller: str) -> None:
    res = ghvppc.simulate("paper-pitch-step", controller, duration=3.0)
    assert isinstance(res, ScenarioResult)
    assert res.completed
    ds = res.to_xarray()
    for name in REQUIRED:
        assert name in ds.data_vars, name
    is_ppc = controller in ("nppc", "ppc")
    for name in PPC_VARS:
        assert (name in ds.data_vars) == is_ppc, name
    attrs = ds.attrs
    assert attrs["scenario"] == "paper-pitch-step"
    assert attrs["controller"] == controller
    assert attrs["seed"] == 0
    assert attrs["package_version"] == ghvppc.__version__
    assert attrs["termination_reason"] == "completed"
    params = json.loads(attrs["parameters"])
    assert params["scenario"]["duration"] == 3.0
    assert params["controller"]["name"] == controller
    assert float(ds.time[-1]) == pytest.approx(3.0)


def test_metrics_method() -> None:
    res = simulate("paper-pitch-step", "nppc", duration=4.0)
    m = res.metrics()
    assert m["termination"] == "completed"
    assert m["step.channel"] == "alpha"
    assert "alpha.overshoot_pct" in m and "alpha.pcr_resets" in m


def test_same_inputs_and_seed_give_bit_identical_results() -> None:
    a = simulate("paper-reentry", "nppc", duration=3.0)
    b = simulate("paper-reentry", "nppc", overrides={"duration": 3.0})
    assert np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u)
    assert np.array_equal(a.diag, b.diag, equal_nan=True)
    c = simulate("paper-reentry", "nppc", duration=3.0, seed=7)
    assert not np.array_equal(a.x, c.x)


def test_structural_draws_come_from_the_seed() -> None:
    from ghvppc.scenarios.loader import load_scenario

    sc = load_scenario("paper-reentry")
    rng = np.random.default_rng(sc.seed)
    expected = 0.2 * rng.uniform(-1.0, 1.0, size=4)
    got = structural_draws(sc)
    assert list(got) == ["mass", "Jx", "Jy", "Jz"]
    assert np.allclose(list(got.values()), expected)
    spec = build_run_spec(sc, "pid")
    assert spec.plant.uncertainty.mass.constant == pytest.approx(expected[0])
    assert spec.model_plant is not None
    assert spec.model_plant.uncertainty.mass.constant == 0.0


def test_sweep_value_and_shock_event() -> None:
    with pytest.raises(ScenarioError, match="shock sweep"):
        build_run_spec("paper-pitch-shock", "nppc")
    spec = build_run_spec("paper-pitch-shock", "nppc", 1.0e7)
    (ev,) = spec.plant.disturbances
    assert (ev.channel, ev.t0, ev.amplitude) == ("M_y", 6.0, 1.0e7)
    with pytest.raises(ScenarioError, match="no shock sweep"):
        build_run_spec("paper-pitch-step", "nppc", 1.0)


def test_unknown_controller_and_bad_controller_params() -> None:
    from ghvppc.scenarios.controllers import ControllerError

    with pytest.raises(ControllerError, match="did you mean 'nppc'"):
        build_run_spec("paper-pitch-step", "nppcc")
    with pytest.raises(ControllerError, match="outer"):
        build_run_spec(
            "paper-pitch-step", "nppc", overrides={"controller_params.nppc.outer.k9": 1.0}
        )


def test_initial_state_is_trimmed() -> None:
    spec = build_run_spec("faithful-pitch-step", "nppc")
    assert spec.x0[0] == 4590.0 and spec.x0[3] == 33000.0
    assert np.degrees(spec.x0[12]) == pytest.approx(-0.0164, abs=1e-3)
    with pytest.raises(ScenarioError, match="cannot be trimmed"):
        build_run_spec("faithful-pitch-step", "nppc", overrides={"initial.alpha_deg": 5.0})


def test_ghvppc_simulate_is_callable_after_submodule_import() -> None:
    import ghvppc.simulate.engine  # noqa: F401  (binds ghvppc.simulate to the package)

    res = ghvppc.simulate("paper-pitch-step", "pid", duration=1.0)
    assert isinstance(res, ScenarioResult) and res.completed


@pytest.mark.parametrize(("scenario", "controller", "sweep"), [
    ("faithful-reentry", "nppc", None), ("paper-pitch-shock", "ppc", 1.0e7),
    ("faithful-pitch-step", "pid", None), ("faithful-reentry", "lqr", None),
])  # fmt: skip
def test_a_repeated_run_spec_equals_a_freshly_built_one(
    scenario: str, controller: str, sweep: float | None
) -> None:
    # build_run_spec keeps the specs of built-in controllers per scenario object; a hit
    # must equal what building from nothing gives, and own its arrays
    from dataclasses import fields

    from ghvppc.simulate import api

    api._SPECS.clear()
    first = build_run_spec(scenario, controller, sweep)
    first.x0[:] = np.nan  # a caller changing its spec does not change the next one
    first.controller_params[:] = np.nan
    first.attrs["scenario"] = "changed"
    first.controller.obj.pack()[:] = np.nan  # lqr's law hands out its own gain array
    hit = build_run_spec(scenario, controller, sweep)
    hit.controller.obj.pack()[:] = np.nan  # ... and a hit's law is not the cached one
    hit.controller_params[:] = np.nan
    hit = build_run_spec(scenario, controller, sweep)
    assert len(api._SPECS) == 1
    api._SPECS.clear()
    fresh = build_run_spec(scenario, controller, sweep)
    for f in fields(fresh):
        a, b = getattr(hit, f.name), getattr(fresh, f.name)
        if isinstance(b, np.ndarray):
            assert a is not b and a.dtype == b.dtype and np.array_equal(a, b), f.name
        elif f.name == "controller":  # the same built-in, shared (a frozen parameter holder)
            assert (a.name, a.compiled, a.ref, a.options) == (b.name, b.compiled, b.ref, b.options)
            assert type(a.obj) is type(b.obj) and np.array_equal(a.obj.pack(), b.obj.pack())
        else:
            assert a == b, f.name


def test_sweep_values_that_compare_equal_are_other_run_specs() -> None:
    # 0.0, -0.0 and 0 compare equal but reach the attrs differently: three entries
    from ghvppc.simulate import api

    api._SPECS.clear()
    got = [build_run_spec("paper-pitch-shock", "ppc", v).attrs for v in (0.0, -0.0, 0)]
    assert len(api._SPECS) == 3
    api._SPECS.clear()
    assert got == [build_run_spec("paper-pitch-shock", "ppc", v).attrs for v in (0.0, -0.0, 0)]
    assert got[0]["parameters"] != got[1]["parameters"] != got[2]["parameters"]


def test_run_specs_of_changed_scenarios_are_not_reused() -> None:
    from ghvppc.vehicle.layout import S_ALPHA

    a = build_run_spec("faithful-pitch-step", "nppc")
    b = build_run_spec("faithful-pitch-step", "nppc", overrides={"initial.alpha_deg": 2.5})
    assert a.x0[S_ALPHA] != b.x0[S_ALPHA]
    c = build_run_spec("faithful-pitch-step", "nppc", overrides={"seed": 11})
    assert c.attrs["seed"] == 11

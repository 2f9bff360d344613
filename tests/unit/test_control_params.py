"""Parameter sets, CP layouts, registry and protocol."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from ghvppc.control import ismc as I
from ghvppc.control import pid as Q
from ghvppc.control.errors import ControllerError
from ghvppc.control.params import (
    DSMCParams,
    InnerLoopGains,
    NPPCParams,
    OuterLoopGains,
    PIDParams,
    PPCParams,
)
from ghvppc.control.registry import BUILTIN, describe, get_controller, load_controller, names


@pytest.mark.parametrize("cls", [NPPCParams, PPCParams, DSMCParams])
def test_ismc_pack_layout(cls):
    p = cls()
    CP = p.pack()
    assert CP.shape == (I.N_ISMC_PARAMS,)
    assert np.all(np.isfinite(CP))
    np.testing.assert_array_equal(CP[I.IP_C_O : I.IP_C_O + 3], p.outer.c_o)
    np.testing.assert_array_equal(CP[I.IP_K2 : I.IP_K2 + 3], p.outer.k2)
    np.testing.assert_array_equal(CP[I.IP_K4 : I.IP_K4 + 3], p.inner.k4)
    np.testing.assert_array_equal(CP[I.IP_PHI_I : I.IP_PHI_I + 3], p.inner.phi)
    assert CP[I.IP_SWITCH] == I.SWITCH_TANH
    assert CP[I.IP_LIMIT] == pytest.approx(math.radians(20.0))
    if cls is NPPCParams:
        arr = p.funnel_beta.to_array()
        base = I.IP_PPC + I.PPC_PARAM_STRIDE
        np.testing.assert_array_equal(CP[base : base + arr.size], arr)
        assert CP[I.IP_EPS_REF] == 0.0
        assert NPPCParams(eps_reference="paper").pack()[I.IP_EPS_REF] == 1.0
    if cls is PPCParams:
        arr = p.funnel_mu.to_array()
        base = I.IP_PPC + 2 * I.PPC_PARAM_STRIDE
        np.testing.assert_array_equal(CP[base : base + arr.size], arr)


def test_same_inner_loop_for_nppc_and_dsmc():
    assert NPPCParams().inner == DSMCParams().inner == PPCParams().inner


def test_pid_pack_layout():
    p = PIDParams()
    CP = p.pack()
    assert CP.shape == (Q.N_PID_PARAMS,)
    np.testing.assert_array_equal(CP[Q.QP_KI_W : Q.QP_KI_W + 3], p.ki_rate)
    assert CP[Q.QP_FF] == 1.0


def test_validation():
    with pytest.raises(ValidationError):
        OuterLoopGains(k2=(1.0, -1.0, 1.0))
    with pytest.raises(ValidationError):
        InnerLoopGains(phi=(0.0, 0.1, 0.1))
    with pytest.raises(ValidationError):
        NPPCParams(bogus=1)  # type: ignore[call-arg]
    with pytest.raises(ValidationError):
        PIDParams(tau_derivative=0.0)
    p = NPPCParams()
    with pytest.raises(ValidationError):
        p.eps_reference = "paper"  # type: ignore[misc]  # frozen


# a trimmed faithful state (V0, h0, alpha = 1 deg, level, no rates) and small errors
_A0 = math.radians(1.0)


@pytest.fixture(scope="module")
def trimmed():
    import ghvppc
    from ghvppc.vehicle.params import PlantParams

    plant = PlantParams()
    x = ghvppc.trim(4590.0, 33000.0, _A0, plant=plant).state(4590.0, 33000.0, _A0)
    return plant, x


def _angular_acceleration(plant, x):
    """(p, q, r)-dot of the plant at state ``x`` (its surfaces at ``x``'s actuator states)."""
    from ghvppc.vehicle.eom import derivative, new_work
    from ghvppc.vehicle.layout import N_STATE, S_DE, S_P

    xd = np.empty(N_STATE)
    P = plant.pack()
    derivative(0.0, x, x[S_DE : S_DE + 3].copy(), P, plant.disturbance_table(), new_work(), xd)
    return xd[S_P : S_P + 3]


@pytest.mark.parametrize("name", list(BUILTIN))
@pytest.mark.parametrize("channel", [0, 1, 2])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_each_builtin_accelerates_toward_the_command(trimmed, name, channel, sign):
    """First sample at trim with a 0.1 deg error on one channel: the commanded surfaces
    accelerate the vehicle toward the command, within the deflection limit.

    At beta = 0 the kinematics give alpha-dot ~ q, beta-dot ~ p sin(alpha) - r cos(alpha)
    and mu-dot ~ p cos(alpha) + r sin(alpha) (docs/model.md), so the matching combination
    of (p, q, r)-dot must have the sign of the error; a pure pitch error must excite
    neither roll nor yaw (symmetric elevons, no rudder).
    """
    from ghvppc.control.diagnostics import N_DIAG
    from ghvppc.vehicle.layout import S_DE

    plant, x = trimmed
    loaded = load_controller(name)
    CP = loaded.params()
    CS = np.zeros(loaded.state_size)
    MP = plant.nominal().pack()
    cmd = np.array([_A0, 0.0, 0.0])
    cmd[channel] += sign * math.radians(0.1)
    loaded.obj.reset(0.0, x.copy(), cmd.copy(), 0.005, CP, CS, MP)
    u, diag = np.zeros(3), np.zeros(N_DIAG)
    loaded.obj.step(0.0, x.copy(), cmd.copy(), np.zeros(3), 0.005, CP, CS, MP, u, diag)
    assert np.all(np.isfinite(u)) and np.all(np.isfinite(diag))
    assert np.all(np.abs(u) <= plant.actuators.limit * (1.0 + 1e-15))
    xu = x.copy()
    xu[S_DE : S_DE + 3] = u
    pd, qd, rd = _angular_acceleration(plant, xu)
    sa, ca = math.sin(_A0), math.cos(_A0)
    drive = (qd, pd * sa - rd * ca, pd * ca + rd * sa)[channel]
    # the trim residual is ~1e-14 rad/s^2 (tests/unit/test_trim*); the responses are > 0.1
    assert sign * drive > 0.1, (name, channel, sign, drive)
    if channel == 0:
        # equal to round-off of the 3x3 allocation (~1e-16 rad; trim rudder ~1e-16 rad)
        assert abs(u[0] - u[1]) < 1e-12 and abs(u[2]) < 1e-12
        assert abs(pd) < 1e-9 and abs(rd) < 1e-9


@pytest.mark.parametrize("name", list(BUILTIN))
def test_name_spec_and_instance_give_the_same_run(name):
    """A built-in by registry name, by its ``module:Name`` spec and as an instance: one run."""
    import ghvppc

    ref = ghvppc.simulate("faithful-pitch-step", name, duration=1.0)
    by_spec = ghvppc.simulate("faithful-pitch-step", BUILTIN[name], duration=1.0)
    inst = ghvppc.simulate("faithful-pitch-step", controller=get_controller(name)(), duration=1.0)
    assert ref.termination == "completed"
    for got in (by_spec, inst):
        for field in ("t", "x", "u", "diag", "flags"):
            np.testing.assert_array_equal(getattr(got, field), getattr(ref, field), err_msg=field)


@pytest.mark.parametrize("name", list(BUILTIN))
def test_builtins_take_the_scenario_actuator_limits(name):
    import json

    from ghvppc.simulate.api import build_run_spec

    spec = build_run_spec(
        "faithful-pitch-step",
        name,
        overrides={"plant.actuators.limit_deg": 15.0, "plant.actuators.rate_limit": 3.0},
    )
    ctrl = json.loads(spec.attrs["parameters"])["controller"]
    ctrl = ctrl.get("common", ctrl)  # the ISMC controllers keep them under common
    assert ctrl["limit"] == math.radians(15.0) and ctrl["rate_limit"] == 3.0


def test_unknown_controller_names_get_the_close_match():
    assert names() == list(BUILTIN) == ["nppc", "ppc", "dsmc", "pid"]
    assert set(describe()) == set(BUILTIN) and all(describe().values())
    for call in (get_controller, load_controller):
        with pytest.raises(ControllerError, match="did you mean 'nppc'") as err:
            call("nppx")
        assert "\n" not in str(err.value)


def test_registry_overrides_with_close_match():
    loaded = load_controller(
        "nppc", {"outer": {"k2": [4.0, 4.0, 4.0]}, "funnel_alpha": {"eta": 2.5}}
    )
    CP = loaded.params()
    assert CP[I.IP_K2] == 4.0
    assert CP[I.IP_PPC + 1] == 2.5  # NP_ETA
    np.testing.assert_array_equal(CP, get_controller("nppc")(loaded.obj.params).pack())
    with pytest.raises(ControllerError, match="did you mean 'k2'"):
        load_controller("nppc", {"outer": {"k22": [1.0, 1.0, 1.0]}})
    with pytest.raises(ControllerError, match="not both"):
        get_controller("nppc")(NPPCParams(), outer={"k2": [1.0, 1.0, 1.0]})
    with pytest.raises(ControllerError, match="expected NPPCParams"):
        get_controller("nppc")(PIDParams())

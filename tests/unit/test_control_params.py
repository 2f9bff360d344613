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
from ghvppc.control.protocol import Controller, FixedGainController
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


def test_registry():
    assert names() == ["nppc", "ppc", "dsmc", "pid"]
    params = {"nppc": NPPCParams, "ppc": PPCParams, "dsmc": DSMCParams, "pid": PIDParams}
    for n, ref in BUILTIN.items():
        cls = get_controller(n)
        # the built-ins are module:Name references, loaded like a plugin's
        assert f"{cls.__module__}:{cls.__qualname__}" == ref
        assert cls.name == n and cls.params_cls is params[n]
        assert describe()[n] == cls.description and cls.description
        assert cls.style["label"]
    # the four kernel pairs are distinct functions (one compiled loop each)
    assert len({(get_controller(n).reset, get_controller(n).step) for n in names()}) == 4
    assert get_controller("pid").state_size == Q.N_PID_STATE
    assert get_controller("nppc").state_size == I.N_ISMC_STATE
    with pytest.raises(ControllerError, match="did you mean 'nppc'"):
        get_controller("nppx")
    with pytest.raises(ControllerError, match="did you mean 'nppc'"):
        load_controller("nppx")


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


def test_protocol():
    c = FixedGainController(np.zeros(3), np.zeros((3, 6)))
    assert isinstance(c, Controller)

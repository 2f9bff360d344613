"""Plant parameters: strict validation, readable errors, and the packed kernel layout."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from ghvppc._validation import StrictModel, format_validation_error
from ghvppc.atmosphere import GM_EARTH, R_EARTH_M
from ghvppc.vehicle import layout as L
from ghvppc.vehicle.params import (
    EQ28_PHASES,
    ActuatorParams,
    DisturbanceEvent,
    Perturbation,
    PlantParams,
    Uncertainty,
    VehicleParams,
)


def _message(model, **kw) -> str:
    with pytest.raises(ValidationError) as ei:
        model(**kw)
    return format_validation_error(ei.value, model)


# ------------------------------------------------------------------ unknown keys


@pytest.mark.parametrize(
    "model,kw,loc,hint",
    [
        (PlantParams, {"aero_varient": "paper"}, "aero_varient", "aero_variant"),
        (PlantParams, {"vehicle": {"mas": 1.0}}, "vehicle.mas", "mass"),
        (PlantParams, {"actuators": {"rate_limt": 5.0}}, "actuators.rate_limt", "rate_limit"),
        (PlantParams, {"uncertainty": {"mass": {"constnt": 0.1}}}, "uncertainty.mass.constnt",
         "constant"),
        (VehicleParams, {"x_gc": 1.0}, "x_gc", "x_cg"),
        (Uncertainty, {"Cmm": {}}, "Cmm", "Cm"),
    ],
)  # fmt: skip
def test_unknown_key_is_an_error_with_close_match(model, kw, loc, hint):
    msg = _message(model, **kw)
    assert f"unknown key {loc!r}" in msg
    assert f"did you mean {hint!r}?" in msg
    assert "allowed:" in msg


def test_unknown_key_inside_disturbance_event_gets_hint():
    msg = _message(PlantParams, disturbances=[{"chanel": "M_x"}])
    assert "did you mean 'channel'?" in msg


def test_no_hint_when_nothing_is_close():
    msg = _message(VehicleParams, zzzzzz=1.0)
    assert "unknown key 'zzzzzz'" in msg and "did you mean" not in msg


def test_range_error_names_field_and_value():
    msg = _message(PlantParams, vehicle={"mass": -1.0})
    assert msg.startswith("vehicle.mass:") and "greater than 0" in msg and "-1.0" in msg


def test_models_are_strict_and_frozen():
    p = PlantParams()
    assert isinstance(p, StrictModel)
    with pytest.raises(ValidationError):
        p.aero_variant = "paper"  # type: ignore[misc]
    assert VehicleParams.field_names() == ["mass", "Jx", "Jy", "Jz", "S", "b", "c", "x_cg"]


# ------------------------------------------------------------------ ranges


@pytest.mark.parametrize(
    "model,kw",
    [
        (VehicleParams, {"mass": 0.0}),
        (VehicleParams, {"Jx": -1.0}),
        (VehicleParams, {"S": 0.0}),
        (VehicleParams, {"x_cg": 30.5}),
        (VehicleParams, {"x_cg": -31.0}),
        (ActuatorParams, {"limit_deg": 0.0}),
        (ActuatorParams, {"limit_deg": 91.0}),
        (ActuatorParams, {"rate_limit": 0.0}),
        (ActuatorParams, {"order": 3}),
        (ActuatorParams, {"tau": 0.0}),
        (ActuatorParams, {"zeta": -0.1}),
        (Perturbation, {"constant": -0.9}),
        (Perturbation, {"constant": 10.0}),
        (Perturbation, {"amplitude": 0.21}),
        (Perturbation, {"amplitude": -0.01}),
        (PlantParams, {"aero_variant": "exact"}),
        (PlantParams, {"earth": "oblate"}),
        (PlantParams, {"alpha_scale": 0.0}),
        (DisturbanceEvent, {"channel": "M_q"}),
        (DisturbanceEvent, {"channel": "M_x", "kind": "ramp"}),
        (DisturbanceEvent, {"channel": "M_x", "t0": -1.0}),
        (DisturbanceEvent, {"channel": "M_x", "duration": -1.0}),
        (DisturbanceEvent, {"channel": "M_x", "frequency": -1.0}),
    ],
)
def test_ranges_enforced(model, kw):
    with pytest.raises(ValidationError):
        model(**kw)


_EDGE_CASES = [
    # (model, extra kwargs, field, the last accepted value, the first rejected one):
    # inclusive bounds accept the bound itself, exclusive bounds only its inner neighbour;
    # the next double outside is rejected, so the edge is exactly where the docs put it
    (VehicleParams, {}, "x_cg", 30.0, math.nextafter(30.0, math.inf)),
    (VehicleParams, {}, "x_cg", -30.0, math.nextafter(-30.0, -math.inf)),
    (ActuatorParams, {}, "limit_deg", 90.0, math.nextafter(90.0, math.inf)),
    (ActuatorParams, {}, "limit_deg", math.nextafter(0.0, 1.0), 0.0),
    (Perturbation, {}, "constant", math.nextafter(-0.9, 0.0), -0.9),
    (Perturbation, {}, "constant", math.nextafter(10.0, 0.0), 10.0),
    (Perturbation, {}, "amplitude", 0.2, math.nextafter(0.2, 1.0)),
    (Perturbation, {}, "amplitude", 0.0, math.nextafter(0.0, -1.0)),
    (DisturbanceEvent, {"channel": "F_D"}, "t0", 0.0, math.nextafter(0.0, -1.0)),
    (DisturbanceEvent, {"channel": "F_D"}, "duration", 0.0, math.nextafter(0.0, -1.0)),
]


@pytest.mark.parametrize(("model", "extra", "field", "edge", "outside"), _EDGE_CASES)
def test_range_edges_accepted(model, extra, field, edge, outside):
    obj = model(**extra, **{field: edge})
    assert getattr(obj, field) == edge  # stored as given, not clipped or rounded
    with pytest.raises(ValidationError) as ei:
        model(**extra, **{field: outside})
    assert field in format_validation_error(ei.value, model)


def test_defaults_are_paper_table_1():
    v = VehicleParams()
    assert (v.mass, v.Jx, v.Jy, v.Jz) == (63500.0, 637234.0, 6101181.0, 6101181.0)
    assert (v.S, v.b, v.c, v.x_cg) == (334.73, 18.288, 24.384, 4.4668)
    a = ActuatorParams()
    assert a.limit_deg == 20.0 and a.rate_limit == 10.0 and a.order == 0
    assert a.limit == math.radians(20.0)


# ------------------------------------------------------------------ packing


def test_pack_layout_matches_layout_indices():
    unc = Uncertainty(
        **{
            name: Perturbation(constant=0.01 * (i + 1), amplitude=0.001 * (i + 1), phase=0.1 * i)
            for i, name in enumerate(L.UNCERTAIN_NAMES)
        }
    )
    veh = VehicleParams(mass=1.0, Jx=2.0, Jy=3.0, Jz=4.0, S=5.0, b=6.0, c=7.0, x_cg=8.0)
    act = ActuatorParams(order=2, limit_deg=15.0, rate_limit=3.0, tau=0.05, wn=40.0, zeta=0.5)
    p = PlantParams(vehicle=veh, actuators=act, earth="spherical", uncertainty=unc)
    P = p.pack()
    assert P.shape == (L.N_PARAMS,) and P.dtype == np.float64
    assert L.N_PARAMS == L.P_UNC + 3 * L.N_UNC + 1  # + the flag P_UNC_VARYING
    expect = {
        L.P_MASS: 1.0, L.P_JX: 2.0, L.P_JY: 3.0, L.P_JZ: 4.0,
        L.P_S: 5.0, L.P_B: 6.0, L.P_C: 7.0, L.P_XCG: 8.0,
        L.P_ALPHA_SCALE: 180.0 / math.pi, L.P_EARTH: 1.0, L.P_RE: R_EARTH_M, L.P_GM: GM_EARTH,
        L.P_ACT_ORDER: 2.0, L.P_ACT_LIMIT: math.radians(15.0), L.P_ACT_RATE: 3.0,
        L.P_ACT_TAU: 0.05, L.P_ACT_WN: 40.0, L.P_ACT_ZETA: 0.5,
    }  # fmt: skip
    for idx, val in expect.items():
        assert P[idx] == val, idx
    for i, _name in enumerate(L.UNCERTAIN_NAMES):
        k = L.P_UNC + 3 * i
        a, phi = 0.001 * (i + 1), 0.1 * i
        assert tuple(P[k : k + 3]) == (0.01 * (i + 1), a * math.cos(phi), a * math.sin(phi))
    assert P[L.P_UNC_VARYING] == 1.0  # harmonic terms present
    # every slot is written by exactly one of the above
    assert len(expect) + 3 * L.N_UNC + 1 == L.N_PARAMS
    assert sorted(expect) == list(range(L.P_UNC))


def test_alpha_scale_variants_and_override():
    assert PlantParams().pack()[L.P_ALPHA_SCALE] == 180.0 / math.pi
    assert PlantParams(aero_variant="paper").pack()[L.P_ALPHA_SCALE] == 5.0
    assert PlantParams(alpha_scale=3.0, aero_variant="paper").pack()[L.P_ALPHA_SCALE] == 3.0
    assert PlantParams().pack()[L.P_EARTH] == 0.0


def test_layout_names_match_indices():
    assert len(L.STATE_NAMES) == len(L.STATE_UNITS) == L.N_STATE == 18
    named = {
        "V": L.S_V, "gamma": L.S_GAMMA, "chi": L.S_CHI, "h": L.S_H, "x": L.S_X, "y": L.S_Y,
        "alpha": L.S_ALPHA, "beta": L.S_BETA, "mu": L.S_MU, "p": L.S_P, "q": L.S_Q, "r": L.S_R,
        "delta_e": L.S_DE, "delta_a": L.S_DA, "delta_r": L.S_DR,
        "delta_e_dot": L.S_DE_DOT, "delta_a_dot": L.S_DA_DOT, "delta_r_dot": L.S_DR_DOT,
    }  # fmt: skip
    for name, idx in named.items():
        assert L.STATE_NAMES[idx] == name
    assert L.N_PLANT == 12 and L.STATE_NAMES[L.N_PLANT] == "delta_e"
    unc = {
        "mass": L.U_MASS,
        "Jx": L.U_JX,
        "Jy": L.U_JY,
        "Jz": L.U_JZ,
        "qbar": L.U_QBAR,
        "CD": L.U_CD,
        "CY": L.U_CY,
        "CL": L.U_CL,
        "Cl": L.U_CLL,
        "Cm": L.U_CM,
        "Cn": L.U_CN,
    }
    for name, idx in unc.items():
        assert L.UNCERTAIN_NAMES[idx] == name
    assert list(Uncertainty.model_fields) == list(L.UNCERTAIN_NAMES)
    ch = {
        "F_D": L.CH_FD,
        "F_Y": L.CH_FY,
        "F_L": L.CH_FL,
        "M_x": L.CH_MX,
        "M_y": L.CH_MY,
        "M_z": L.CH_MZ,
    }
    for name, idx in ch.items():
        assert L.DISTURBANCE_CHANNELS[idx] == name
    kinds = {"pulse": L.K_PULSE, "step": L.K_STEP, "sine": L.K_SINE, "halfsine": L.K_HALFSINE}
    for name, idx in kinds.items():
        assert L.DISTURBANCE_KINDS[idx] == name  # fmt: skip


def test_disturbance_table_columns():
    ev = [
        DisturbanceEvent(channel="M_y", kind="halfsine", t0=6.0, duration=0.5, amplitude=2e6),
        DisturbanceEvent(channel="F_L", kind="sine", t0=1.0, duration=3.0, amplitude=-5.0,
                         frequency=2.0, phase=0.3),
    ]  # fmt: skip
    D = PlantParams(disturbances=ev).disturbance_table()
    assert D.shape == (2, L.N_DCOL)
    assert tuple(D[0]) == (L.CH_MY, L.K_HALFSINE, 6.0, 0.5, 2e6, 0.0, 0.0)
    assert tuple(D[1]) == (L.CH_FL, L.K_SINE, 1.0, 3.0, -5.0, 2.0, 0.3)
    assert PlantParams().disturbance_table().shape == (0, L.N_DCOL)
    assert isinstance(PlantParams(disturbances=ev).disturbances, tuple)


def test_eq28_and_random_structural_uncertainty():
    u = Uncertainty.eq28({"mass": 0.1})
    for name, ph in EQ28_PHASES.items():
        pert = getattr(u, name)
        assert (pert.constant, pert.amplitude, pert.phase) == (0.0, 0.1, ph)
    assert u.mass.constant == 0.1 and u.Jx == Perturbation()
    r1 = Uncertainty.random_structural(np.random.default_rng(5))
    r2 = Uncertainty.random_structural(np.random.default_rng(5))
    assert r1 == r2
    for name in ("mass", "Jx", "Jy", "Jz"):
        c = getattr(r1, name).constant
        assert -0.2 <= c <= 0.2 and c != 0.0


def test_nominal_strips_uncertainty_and_disturbances():
    p = PlantParams(
        aero_variant="paper",
        uncertainty=Uncertainty.eq28(),
        disturbances=[DisturbanceEvent(channel="M_x", amplitude=1.0)],
    )
    n = p.nominal()
    assert n.uncertainty == Uncertainty() and n.disturbances == ()
    assert n.aero_variant == "paper" and n.vehicle == p.vehicle


def test_pack_again_gives_the_same_values_in_a_new_array():
    # PlantParams.pack remembers recent objects (frozen): a repeat is a copy of the first
    p = PlantParams(uncertainty=Uncertainty.eq28({"mass": 0.1}))
    first = p.pack()
    first[:] = -1.0  # the caller owns its array
    again = p.pack()
    assert again is not first
    np.testing.assert_array_equal(again, p._pack())
    other = p.model_copy(update={"vehicle": VehicleParams(mass=2.0)})
    assert other.pack()[L.P_MASS] == 2.0 and p.pack()[L.P_MASS] == 63500.0


def test_number_checks_per_class_reject_what_the_annotation_tests_reject():
    """``reject_non_numbers`` (annotations read once per class) rejects exactly the values
    ``_bool_where_number`` or ``_text_where_number`` reject, field by field, also on
    repeated validations, with the message of the first."""
    from typing import Annotated, Any, Literal

    from pydantic import Field

    from ghvppc._validation import (
        StrictModel,
        _bool_where_number,
        _number_checks,
        _text_where_number,
        reject_non_numbers,
    )

    class M(StrictModel):
        f: float = 0.0
        i: int = 0
        oi: int | None = None
        b: bool = False
        fb: float | bool = 0.0
        fs: float | str = 0.0
        a: Annotated[float, Field(ge=0.0)] = 0.0
        t: tuple[float, ...] = ()
        ti: tuple[int, ...] = ()
        nt: tuple[tuple[float, ...], ...] = ()
        lb: list[bool] = []
        lit: Literal[1, True] = 1
        ilit: Literal[0, 1, 2] = 0
        s: str = ""
        anything: Any = None
        aliased: float = Field(0.0, alias="al")

    values = [True, False, 1.0, 2, "x", "10", None, (1.0, True), [True], ((1.0,), (True,)),
              (), [[]], (1, 2.0), ("1",), (("2",),)]  # fmt: skip
    for _ in range(2):  # the second pass reads the cached checks
        for name, field in M.model_fields.items():
            key = field.alias or name
            for v in values:
                is_bool = _bool_where_number(field.annotation, v)
                text = _text_where_number(field.annotation, v)
                try:
                    reject_non_numbers(M, {key: v})
                    got = None
                except ValueError as exc:
                    got = str(exc)
                    assert got.startswith(f"{name}: ")
                assert (got is not None) == (is_bool or text is not None), (name, v)
                if got is not None and not isinstance(v, list | tuple):
                    want = ("a boolean is not a number" if is_bool else
                            "must be an integer, got a float" if text == "a float" else
                            "a string is not a number")  # fmt: skip
                    assert want in got, (name, v, got)
    assert {c[0] for c in _number_checks(M)} == {"f", "i", "oi", "fb", "fs", "a", "t", "ti",
                                                 "nt", "ilit", "aliased"}  # fmt: skip
    with pytest.raises(ValueError, match="boolean"):
        M.model_validate({"t": [1.0, True]})
    with pytest.raises(ValueError, match="string"):
        M.model_validate({"f": "10"})
    with pytest.raises(ValueError, match="integer"):
        M.model_validate({"i": 3.0})
    assert M.model_validate({"b": True, "lb": [True], "fs": "x", "fb": True}).b is True


def test_packed_uncertainty_rows_are_the_layouts_pack_of_each_term():
    """``_pack`` fills the uncertainty rows directly: the values ``UNCERTAINTY_TERM.pack``
    gives for each term (and the term layout is the three entries it fills)."""
    assert L.UNCERTAINTY_TERM.names == ("constant", "a_cos_phi", "a_sin_phi")
    rng = np.random.default_rng(4)
    for _ in range(20):
        terms = {name: {"constant": float(rng.uniform(-0.3, 0.3)),
                        "amplitude": float(rng.uniform(0.0, 0.2)),
                        "phase": float(rng.uniform(-4.0, 4.0))}
                 for name in L.UNCERTAIN_NAMES if rng.random() < 0.7}  # fmt: skip
        plant = PlantParams.model_validate({"uncertainty": terms})
        want = np.concatenate([
            L.UNCERTAINTY_TERM.pack({
                "constant": getattr(plant.uncertainty, n).constant,
                "a_cos_phi": getattr(plant.uncertainty, n).amplitude
                * math.cos(getattr(plant.uncertainty, n).phase),
                "a_sin_phi": getattr(plant.uncertainty, n).amplitude
                * math.sin(getattr(plant.uncertainty, n).phase),
            })
            for n in L.UNCERTAIN_NAMES
        ])  # fmt: skip
        got = np.asarray(L.PLANT_PARAMS.unpack(plant._pack())["uncertainty"])
        assert got.tobytes() == want.tobytes()

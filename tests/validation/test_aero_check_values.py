"""The database's own check values (winged_cone_aero.md Sec. 8) through the public API.

Inputs are given in degrees in the JSON; ``ghvppc.aero.pieces`` and
``ghvppc.aero.coefficients`` take radians.

Tolerance ``REL = 1e-9``: the JSON prints the check values with 10 significant
digits (e.g. ``Cl = 0.0001296266017``), so their own rounding is up to
``0.5e-9 / 1.296`` = 3.9e-10 relative; the kernels' evaluation error is
~1e-15 relative to sum|terms| (tests/unit/test_aero.py), negligible here.
``beta`` is recomputed as ``radians(0.5)``; the JSON's ``beta_rad`` agrees with
it to 3e-12 relative.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from importlib import resources
from pathlib import Path

import pytest

import ghvppc.aero as aero

REL = 1e-9
CV = aero.check_values()
A = CV["point_A"]
INP = A["inputs"]


def _pieces(delta_e_deg):
    return aero.pieces(
        INP["Ma"],
        math.radians(INP["alpha_deg"]),
        math.radians(delta_e_deg),
        math.radians(INP["delta_a_deg"]),
        math.radians(INP["delta_r_deg"]),
    )


def _totals(delta_e_deg):
    w = INP["p_q_r_rad_s"]
    return aero.coefficients(
        INP["Ma"],
        math.radians(INP["alpha_deg"]),
        math.radians(INP["beta_deg"]),
        math.radians(delta_e_deg),
        math.radians(INP["delta_a_deg"]),
        math.radians(INP["delta_r_deg"]),
        w,
        w,
        w,
        INP["V_m_s"],
    )


def test_check_value_inputs_are_consistent():
    assert INP["beta_rad"] == pytest.approx(math.radians(INP["beta_deg"]), rel=1e-10)
    assert INP["b_m"] == aero.B_SPAN_M and INP["c_m"] == aero.C_MAC_M
    nd = A["nondimensional_rates"]
    w, v = INP["p_q_r_rad_s"], INP["V_m_s"]
    assert nd["pb_2V"] == pytest.approx(w * aero.B_SPAN_M / (2 * v), rel=REL)
    assert nd["rb_2V"] == pytest.approx(w * aero.B_SPAN_M / (2 * v), rel=REL)
    assert nd["qc_2V"] == pytest.approx(w * aero.C_MAC_M / (2 * v), rel=REL)


@pytest.mark.parametrize("name", sorted(A["pieces"]))
def test_point_a_pieces(name):
    got = float(_pieces(INP["delta_e_deg"])[name])
    assert got == pytest.approx(A["pieces"][name], rel=REL)


def test_point_a_has_all_28_pieces():
    assert set(A["pieces"]) == set(aero.PIECE_NAMES)


@pytest.mark.parametrize("name", aero.TOTAL_NAMES)
def test_point_a_totals(name):
    got = float(_totals(INP["delta_e_deg"])[name])
    assert got == pytest.approx(A["totals"][name], rel=REL)


def test_point_b_changed_pieces_and_unchanged_rest():
    b = CV["point_B"]
    pb = _pieces(-INP["delta_e_deg"])
    pa = _pieces(INP["delta_e_deg"])
    for name, val in b["pieces_changed"].items():
        assert float(pb[name]) == pytest.approx(val, rel=REL), name
    for name in aero.PIECE_NAMES:
        if name not in b["pieces_changed"]:
            assert pb[name] == pa[name], name  # only the left-elevon pieces move
    assert set(b["pieces_changed"]) == {n for n in aero.PIECE_NAMES if n.endswith("_de")}


@pytest.mark.parametrize("name", aero.TOTAL_NAMES)
def test_point_b_totals(name):
    got = float(_totals(-INP["delta_e_deg"])[name])
    assert got == pytest.approx(CV["point_B"]["totals"][name], rel=REL)


def test_point_b_roll_sign_right_wing_down():
    """Right elevon up, left down (delta_a > 0, delta_e < 0) rolls right wing down (Cl > 0)."""
    pb = _pieces(-INP["delta_e_deg"])
    assert pb["Cl_de"] + pb["Cl_da"] > 0.0


#: SHA-256 of the project's shared reference file shared/data/winged_cone_aero.json
#: (/work/shared/data in the project tree); the packaged copy must be byte-identical.
SHARED_AERO_SHA256 = "9a277ec16608e5706ee50889924dbff2d456b8e204ecc673584549410f6736b2"


def _shared_reference() -> Path | None:
    """The shared reference file, looked for relative to the repository and its parents."""
    env = os.environ.get("GHVPPC_SHARED")
    roots = [Path(env)] if env else []
    here = Path(__file__).resolve()
    roots += [p / "shared" for p in here.parents] + [Path("/work/shared")]
    for root in roots:
        f = root / "data" / "winged_cone_aero.json"
        if f.is_file():
            return f
    return None


def test_packaged_json_is_the_shared_reference_copy():
    """The package carries its own copy; it must equal the project's shared reference file.

    The test carries the reference's SHA-256, so it runs (never skips) in a clone
    anywhere; when the shared file itself is reachable it is checked as well.
    """
    packaged = resources.files("ghvppc").joinpath("data/winged_cone_aero.json").read_bytes()
    assert hashlib.sha256(packaged).hexdigest() == SHARED_AERO_SHA256
    shared = _shared_reference()
    if shared is not None:
        assert hashlib.sha256(shared.read_bytes()).hexdigest() == SHARED_AERO_SHA256
    assert json.loads(packaged)["check_values"] == CV

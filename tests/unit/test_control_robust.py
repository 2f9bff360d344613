"""model_deviations: the lumped Delta_s, Delta_f of eq. (18) against known perturbations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ghvppc.control.robust import model_deviations
from ghvppc.vehicle.params import DisturbanceEvent, Perturbation, PlantParams, Uncertainty
from ghvppc.vehicle.trim import trim


def _state() -> np.ndarray:
    tr = trim(4590.0, 33000.0, math.radians(1.0), plant=PlantParams())
    return tr.state(4590.0, 33000.0, math.radians(1.0), 0.0, 0.0, 0.0)


def test_nominal_plant_has_no_deviation_and_nan_rows_stay_nan():
    x = np.vstack([_state(), np.full(18, np.nan)])
    nom = PlantParams()
    ds, df = model_deviations(np.zeros(2), x, np.zeros((2, 3)), nom.pack(),
                              nom.disturbance_table(), nom.pack())  # fmt: skip
    assert np.all(ds[0] == 0.0) and np.all(df[0] == 0.0)
    assert np.all(np.isnan(ds[1])) and np.all(np.isnan(df[1]))


def test_pitch_moment_pulse_is_delta_f_exactly():
    # a pulse M_y of 1e6 N m: Delta_f,q = M_y / J_y while it acts, 0 before
    x = _state()
    nom = PlantParams()
    ev = DisturbanceEvent(channel="M_y", kind="pulse", t0=1.0, duration=0.5, amplitude=1.0e6)
    true = nom.model_copy(update={"disturbances": (ev,)})
    t = np.array([0.5, 1.2])
    ds, df = model_deviations(t, np.vstack([x, x]), np.zeros((2, 3)), true.pack(),
                              true.disturbance_table(), nom.pack())  # fmt: skip
    assert df[0, 0] == 0.0
    assert df[1, 0] == pytest.approx(1.0e6 / nom.vehicle.Jy, rel=1e-12)
    assert np.all(ds == 0.0)  # a moment does not enter the angle kinematics


def test_lift_uncertainty_is_delta_s_alpha_g_over_v_scaled():
    # CL x 1.1: Delta_s,alpha = -Delta q_w / cos(beta) = -0.1 L / (m V) at beta = 0
    x = _state()
    nom = PlantParams()
    unc = Uncertainty(CL=Perturbation(constant=0.1))
    true = nom.model_copy(update={"uncertainty": unc})
    ds, _df = model_deviations(np.zeros(1), x[None, :], np.zeros((1, 3)), true.pack(),
                               true.disturbance_table(), nom.pack())  # fmt: skip
    from ghvppc.vehicle.eom import forces_moments, new_work

    lift = forces_moments(0.0, x, nom.pack(), new_work())[0]
    assert ds[0, 0] == pytest.approx(-0.1 * lift / (nom.vehicle.mass * x[0]), rel=1e-9)

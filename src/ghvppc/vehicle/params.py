"""Frozen, validated plant parameters and their packing into kernel arrays."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, field_validator

from ghvppc._validation import StrictModel
from ghvppc.aero.api import alpha_scale_for
from ghvppc.atmosphere.gravity import GM_EARTH, R_EARTH_M
from ghvppc.vehicle import layout as L

#: eq. (28) phases of the six aero-coefficient perturbations (rad).
EQ28_PHASES: dict[str, float] = {
    "CD": 0.0,
    "CY": 0.8 * math.pi,
    "CL": 1.6 * math.pi,
    "Cl": 0.4 * math.pi,
    "Cm": 1.2 * math.pi,
    "Cn": 2.0 * math.pi,
}


class VehicleParams(StrictModel):
    """Mass, inertia and reference geometry (paper Table 1, SI)."""

    mass: float = Field(63500.0, gt=0, description="mass m0, kg")
    Jx: float = Field(637234.0, gt=0, description="roll inertia, kg m^2")
    Jy: float = Field(6101181.0, gt=0, description="pitch inertia, kg m^2")
    Jz: float = Field(6101181.0, gt=0, description="yaw inertia, kg m^2")
    S: float = Field(334.73, gt=0, description="reference area, m^2")
    b: float = Field(18.288, gt=0, description="span, m")
    c: float = Field(24.384, gt=0, description="mean aerodynamic chord, m")
    x_cg: float = Field(4.4668, ge=-30.0, le=30.0, description="MRC to c.g., positive aft, m")


class ActuatorParams(StrictModel):
    """Control-surface actuators (all three surfaces alike)."""

    limit_deg: float = Field(20.0, gt=0, le=90.0, description="amplitude limit, deg")
    rate_limit: float = Field(10.0, gt=0, description="rate limit, rad/s")
    order: Literal[0, 1, 2] = Field(
        0, description="0 ideal rate/amplitude-limited ZOH, 1 first-order, 2 second-order servo"
    )
    tau: float = Field(0.02, gt=0, description="first-order servo time constant, s")
    wn: float = Field(60.0, gt=0, description="second-order servo natural frequency, rad/s")
    zeta: float = Field(0.7, gt=0, description="second-order servo damping ratio")

    @property
    def limit(self) -> float:
        """Amplitude limit in rad."""
        return math.radians(self.limit_deg)


class Perturbation(StrictModel):
    """Multiplicative perturbation ``Delta(t) = constant + amplitude * sum_k sin(w_k t + phase)``.

    ``w_k = 0.5, 1, 1.5, 2 rad/s`` (eq. 28's form); the true value is
    ``(1 + Delta(t)) * nominal`` (eq. 3).
    """

    constant: float = Field(0.0, gt=-0.9, lt=10.0)
    amplitude: float = Field(0.0, ge=0.0, le=0.2)
    phase: float = 0.0


class Uncertainty(StrictModel):
    """True-plant deviations from the nominal model (the controller never sees them)."""

    mass: Perturbation = Perturbation()
    Jx: Perturbation = Perturbation()
    Jy: Perturbation = Perturbation()
    Jz: Perturbation = Perturbation()
    qbar: Perturbation = Perturbation()
    CD: Perturbation = Perturbation()
    CY: Perturbation = Perturbation()
    CL: Perturbation = Perturbation()
    Cl: Perturbation = Perturbation()
    Cm: Perturbation = Perturbation()
    Cn: Perturbation = Perturbation()

    @classmethod
    def eq28(
        cls, structural: dict[str, float] | None = None, amplitude: float = 0.1
    ) -> Uncertainty:
        """Eq. (28) aero perturbations plus optional constant structural deviations."""
        kw: dict[str, Perturbation] = {
            k: Perturbation(amplitude=amplitude, phase=ph) for k, ph in EQ28_PHASES.items()
        }
        for k, v in (structural or {}).items():
            kw[k] = Perturbation(constant=v)
        return cls(**kw)

    @classmethod
    def random_structural(
        cls, rng: np.random.Generator, spread: float = 0.2, aero_amplitude: float = 0.1
    ) -> Uncertainty:
        """The paper's ``m (1 + 0.2 rand)``, ``J (1 + 0.2 rand)``, rand ~ U(-1, 1), plus eq. 28."""
        draws = rng.uniform(-1.0, 1.0, size=4)
        structural = {
            k: spread * float(d) for k, d in zip(("mass", "Jx", "Jy", "Jz"), draws, strict=True)
        }
        return cls.eq28(structural, amplitude=aero_amplitude)


class DisturbanceEvent(StrictModel):
    """One external force or moment disturbance."""

    channel: Literal["F_D", "F_Y", "F_L", "M_x", "M_y", "M_z"]
    kind: Literal["pulse", "step", "sine", "halfsine"] = "pulse"
    t0: float = Field(0.0, ge=0.0, description="start time, s")
    duration: float = Field(0.0, ge=0.0, description="active time, s (ignored by step)")
    amplitude: float = Field(0.0, description="N or N m")
    frequency: float = Field(0.0, ge=0.0, description="sine frequency, rad/s")
    phase: float = 0.0


#: recently packed plants, keyed on the object (the entry keeps it alive, so its id is
#: not reused); packing cost ~50-100 us, a simulate() call packs two (true plant, model)
_PACKED: dict[int, tuple[PlantParams, NDArray[np.float64]]] = {}
_PACKED_SIZE = 64


class PlantParams(StrictModel):
    """Everything the true plant needs, except the initial state."""

    vehicle: VehicleParams = VehicleParams()
    actuators: ActuatorParams = ActuatorParams()
    aero_variant: Literal["faithful", "paper"] = "faithful"
    alpha_scale: float | None = Field(
        None, gt=0.0, description="override: alpha_poly = alpha_scale * alpha[rad]"
    )
    earth: Literal["flat", "spherical"] = "flat"
    uncertainty: Uncertainty = Uncertainty()
    disturbances: tuple[DisturbanceEvent, ...] = ()

    @field_validator("disturbances", mode="before")
    @classmethod
    def _tuple(cls, v: object) -> object:
        return tuple(v) if isinstance(v, list) else v

    @property
    def alpha_factor(self) -> float:
        """Factor mapping alpha [rad] into the polynomials."""
        if self.alpha_scale is not None:
            return float(self.alpha_scale)
        return alpha_scale_for(self.aero_variant)

    def pack(self) -> NDArray[np.float64]:
        """Packed parameter vector for the kernels (layout ``vehicle.layout.PLANT_PARAMS``).

        A new array each call; the values of a recently packed object are remembered
        (the object is frozen), so packing it again is a copy.
        """
        hit = _PACKED.get(id(self))
        if hit is not None and hit[0] is self:
            return hit[1].copy()
        packed = self._pack()
        if len(_PACKED) >= _PACKED_SIZE:
            del _PACKED[next(iter(_PACKED))]
        _PACKED[id(self)] = (self, packed.copy())
        return packed

    def _pack(self) -> NDArray[np.float64]:
        v = self.vehicle
        a = self.actuators
        # the rows of L.UNCERTAINTY_TERM (what its ``pack`` gives, without a dict and a
        # checked layout walk per term: a campaign packs a new true plant every run)
        unc = np.empty((L.N_UNC, L.N_UT))
        for i, name in enumerate(L.UNCERTAIN_NAMES):
            pert: Perturbation = getattr(self.uncertainty, name)
            unc[i, L.UT_C] = pert.constant
            unc[i, L.UT_ACOS] = pert.amplitude * math.cos(pert.phase)
            unc[i, L.UT_ASIN] = pert.amplitude * math.sin(pert.phase)
        return L.PLANT_PARAMS.pack(
            {
                "mass": v.mass,
                "Jx": v.Jx,
                "Jy": v.Jy,
                "Jz": v.Jz,
                "S": v.S,
                "b": v.b,
                "c": v.c,
                "x_cg": v.x_cg,
                "alpha_scale": self.alpha_factor,
                "earth": 0.0 if self.earth == "flat" else 1.0,
                "R_E": R_EARTH_M,
                "GM": GM_EARTH,
                "order": float(a.order),
                "limit": a.limit,
                "rate_limit": a.rate_limit,
                "tau": a.tau,
                "wn": a.wn,
                "zeta": a.zeta,
                "uncertainty": unc.reshape(-1),
                # bit-identical shortcut (vehicle.eom.time_varying): NaN counts as nonzero
                "time_varying": float(bool(np.any(unc[:, [L.UT_ACOS, L.UT_ASIN]] != 0.0))),
            }
        )

    def nominal(self) -> PlantParams:
        """The same plant without uncertainty and disturbances (the controller's model)."""
        return self.model_copy(update={"uncertainty": Uncertainty(), "disturbances": ()})

    def disturbance_table(self) -> NDArray[np.float64]:
        """Disturbance events as the kernels' ``(n, 7)`` table."""
        D = np.zeros((len(self.disturbances), L.N_DCOL))
        for j, ev in enumerate(self.disturbances):
            D[j] = L.DISTURBANCE_COLUMNS.pack(
                {
                    "channel": L.DISTURBANCE_CHANNELS.index(ev.channel),
                    "kind": L.DISTURBANCE_KINDS.index(ev.kind),
                    "t0": ev.t0,
                    "duration": ev.duration,
                    "amplitude": ev.amplitude,
                    "frequency": ev.frequency,
                    "phase": ev.phase,
                }
            )
        return D

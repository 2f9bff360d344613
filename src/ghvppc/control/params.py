"""Validated, frozen parameter sets of the built-in controllers, with their CP packing.

All values are SI (rad, rad/s, s); per-channel triples are ordered
``(alpha, beta, mu)`` for the outer loop and ``(q, r, p)`` for the inner loop.
Every class derives from :class:`ghvppc._validation.StrictModel` (unknown keys
are errors, instances are frozen) and has ``.pack() -> ndarray`` returning the
compiled kernel's parameter array ``CP`` (layouts in :mod:`ghvppc.control.ismc`,
:mod:`ghvppc.control.pid` and ``docs/controllers.md``).

The defaults are one set for both aero variants; their reasoning is in
``docs/controllers.md`` (section "Parameter choices").
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from ghvppc._validation import StrictModel
from ghvppc.control import ismc as _I
from ghvppc.control import pid as _Q
from ghvppc.control.search import SearchDim
from ghvppc.ppc.params import ConventionalPPCParams, NovelPPCParams

__all__ = [
    "ConventionalPPCParams",
    "DSMCParams",
    "ISMCCommon",
    "InnerLoopGains",
    "NPPCParams",
    "NovelPPCParams",
    "OuterLoopGains",
    "PIDParams",
    "PPCParams",
    "default_conventional_funnel",
    "default_novel_funnel",
]

Vec3 = tuple[float, float, float]
_SWITCH = {"sign": _I.SWITCH_SIGN, "tanh": _I.SWITCH_TANH, "sat": _I.SWITCH_SAT}
_DEG = math.pi / 180.0


def _nonneg(v: Vec3, name: str) -> Vec3:
    if any(not math.isfinite(x) or x < 0.0 for x in v):
        raise ValueError(f"{name} entries must be finite and >= 0, got {v}")
    return v


def _pos(v: Vec3, name: str) -> Vec3:
    if any(not math.isfinite(x) or x <= 0.0 for x in v):
        raise ValueError(f"{name} entries must be finite and > 0, got {v}")
    return v


#: Assumption 1 bounds: sup |Delta_s| (alpha, beta, mu) and sup |Delta_f| (q, r, p)
#: measured by tools/robust_bounds.py over the packaged scenarios and 20 dispersed seeds
#: of faithful-reentry (1.63e-3 / 2.1e-6 / 9.7e-6 rad/s; 0.385 / 6.3e-4 / 0.038 rad/s^2),
#: rounded up (docs/controllers.md section 9.1)
DELTA_SE_DEFAULT = (0.002, 0.002, 0.002)
DELTA_FE_DEFAULT = (0.4, 0.1, 0.1)


class OuterLoopGains(StrictModel):
    """Angle-loop ISMC gains (eqs. 21, 22, 24), channels (alpha, beta, mu).

    With the PPC transforms, ``eps`` and ``sigma_o`` are dimensionless, so
    ``k1, k2, c_o`` are in 1/s and ``delta_sE`` (the bound of ``Delta_s`` in
    ``e``-space) in rad/s; for the raw-error DSMC ``sigma_o`` is in rad and ``k1``
    in rad/s.  ``phi`` is the boundary-layer width of tanh/sat (unit of sigma),
    ``imax`` the clamp of the integral contribution ``|c_o int eps dt|``.
    """

    c_o: Vec3 = Field(default=(2.0, 2.0, 2.0), description="integral coefficient c_o, 1/s")
    k1: Vec3 = Field(default=(0.1, 0.1, 0.1), description="reaching-law switching gain k1")
    k2: Vec3 = Field(default=(3.0, 3.0, 3.0), description="reaching-law proportional gain k2, 1/s")
    delta_sE: Vec3 = Field(
        default=DELTA_SE_DEFAULT, description="bound of Delta_s (Assumption 1), rad/s"
    )
    phi: Vec3 = Field(default=(0.1, 0.1, 0.1), description="boundary-layer width")
    imax: Vec3 = Field(default=(5.0, 5.0, 5.0), description="clamp of |c_o * integral|")

    @model_validator(mode="after")
    def _check(self) -> OuterLoopGains:
        for n in ("c_o", "k1", "k2", "delta_sE"):
            _nonneg(getattr(self, n), n)
        _pos(self.phi, "phi")
        _pos(self.imax, "imax")
        return self


class InnerLoopGains(StrictModel):
    """Rate-loop ISMC gains (eqs. 25, 26), channels (q, r, p); units 1/s and rad/s^2."""

    c_i: Vec3 = Field(default=(10.0, 10.0, 10.0), description="integral coefficient c_i, 1/s")
    k3: Vec3 = Field(default=(0.1, 0.1, 0.1), description="switching gain k3, rad/s^2")
    k4: Vec3 = Field(default=(20.0, 20.0, 20.0), description="proportional gain k4, 1/s")
    delta_fE: Vec3 = Field(
        default=DELTA_FE_DEFAULT, description="bound of Delta_f (Assumption 1), rad/s^2"
    )
    phi: Vec3 = Field(default=(0.05, 0.05, 0.05), description="boundary-layer width, rad/s")
    imax: Vec3 = Field(default=(1.0, 1.0, 1.0), description="clamp of |c_i * integral|, rad/s")

    @model_validator(mode="after")
    def _check(self) -> InnerLoopGains:
        for n in ("c_i", "k3", "k4", "delta_fE"):
            _nonneg(getattr(self, n), n)
        _pos(self.phi, "phi")
        _pos(self.imax, "imax")
        return self


class ISMCCommon(StrictModel):
    """Settings shared by NPPC, PPC and DSMC."""

    switching: Literal["tanh", "sign", "sat"] = Field(
        default="tanh", description="switching function of both reaching laws (Remark 6: tanh)"
    )
    tau_rate_filter: float = Field(
        default=0.02, gt=0.0, le=1.0, description="time constant of the omega_v filter, s"
    )
    limit: float = Field(
        default=20.0 * _DEG, gt=0.0, le=math.pi / 2, description="deflection limit, rad"
    )
    rate_limit: float = Field(default=10.0, gt=0.0, description="deflection rate limit, rad/s")
    rcond_min: float = Field(
        default=1e-4, ge=0.0, lt=1.0, description="direct-solve rcond threshold"
    )
    dls_damping: float = Field(default=1e-3, gt=0.0, lt=1.0, description="relative DLS damping")
    antiwindup: bool = Field(default=True, description="conditional integration on saturation")


def default_novel_funnel() -> NovelPPCParams:
    """Default novel-PPC funnel of one channel (rad); reasoning in docs/controllers.md."""
    return NovelPPCParams(
        lam=2.0,
        eta=1.5,
        zeta=2.0 * 0.25 * _DEG,
        xi=1.5 * 0.25 * _DEG,
        g01=1.0 * _DEG,
        g02=5.0 * _DEG,
        z0=0.25 * _DEG,
        a=1.0 * _DEG,
        kappa_min=1e-6,
        containment_margin=0.05,
        trigger_margin=0.0,
    )


def default_conventional_funnel() -> ConventionalPPCParams:
    """Default conventional-PPC funnel of one channel (rad)."""
    return ConventionalPPCParams(rho0=5.0 * _DEG, rho_inf=2.0 * _DEG, l=1.0, M=1.0, kappa_min=1e-6)


def _pack_ismc(
    common: ISMCCommon,
    outer: OuterLoopGains,
    inner: InnerLoopGains,
    funnels: tuple[NDArray[np.float64], ...] | None,
    eps_reference: str = "zero_error",
) -> NDArray[np.float64]:
    ppc = np.zeros(3 * _I.PPC_PARAM_STRIDE)
    if funnels is not None:
        for i, arr in enumerate(funnels):
            base = i * _I.PPC_PARAM_STRIDE
            ppc[base : base + arr.size] = arr
    return _I.ISMC_PARAMS.pack(
        {
            "switching": _SWITCH[common.switching],
            "tau_rate_filter": common.tau_rate_filter,
            "limit": common.limit,
            "rate_limit": common.rate_limit,
            "rcond_min": common.rcond_min,
            "dls_damping": common.dls_damping,
            "antiwindup": 1.0 if common.antiwindup else 0.0,
            "eps_reference": 0.0 if eps_reference == "zero_error" else 1.0,
            "c_o": outer.c_o,
            "k1": outer.k1,
            "k2": outer.k2,
            "delta_sE": outer.delta_sE,
            "phi_outer": outer.phi,
            "imax_outer": outer.imax,
            "c_i": inner.c_i,
            "k3": inner.k3,
            "k4": inner.k4,
            "delta_fE": inner.delta_fE,
            "phi_inner": inner.phi,
            "imax_inner": inner.imax,
            "ppc": ppc,
        }
    )


#: tunable ISMC gains of the PPC-transformed controllers (NPPC, PPC): ``eps`` and ``sigma_o``
#: are dimensionless, so k1 is in 1/s; bounds one decade or more around the defaults, two
#: or more below them for c_o, k3 and k4 (a first 300-trial benchmark put the optimum of
#: several controllers on the lower bounds 0.2, 0.01 and 2 of a narrower box)
_PPC_ISMC_SPACE: tuple[SearchDim, ...] = (
    SearchDim("outer.c_o", 0.02, 20.0, unit="1/s"),
    SearchDim("outer.k1", 0.01, 1.0, unit="1/s"),
    SearchDim("outer.k2", 0.3, 30.0, unit="1/s"),
    SearchDim("inner.c_i", 1.0, 100.0, unit="1/s"),
    SearchDim("inner.k3", 0.001, 1.0, unit="rad/s^2"),
    SearchDim("inner.k4", 0.5, 200.0, unit="1/s"),
)


class NPPCParams(StrictModel):
    """Novel PPC + dual-loop ISMC (paper §3): AAC funnel, PCR, T2, ISMC loops."""

    common: ISMCCommon = ISMCCommon()
    outer: OuterLoopGains = OuterLoopGains()
    inner: InnerLoopGains = InnerLoopGains()
    funnel_alpha: NovelPPCParams = Field(default_factory=default_novel_funnel)
    funnel_beta: NovelPPCParams = Field(default_factory=default_novel_funnel)
    funnel_mu: NovelPPCParams = Field(default_factory=default_novel_funnel)
    eps_reference: Literal["zero_error", "paper"] = Field(
        default="zero_error",
        description="outer loop regulates eps - T2(0) (zero_error, corrected) or eps (paper)",
    )

    @classmethod
    def search_space(cls) -> tuple[SearchDim, ...]:
        """Tunable parameters (the ISMC gains of both loops; the funnel stays as designed)."""
        return _PPC_ISMC_SPACE

    def pack(self) -> NDArray[np.float64]:
        """Parameter array ``CP`` (layout ``IP_*`` of :mod:`ghvppc.control.ismc`)."""
        f = (self.funnel_alpha, self.funnel_beta, self.funnel_mu)
        return _pack_ismc(
            self.common, self.outer, self.inner, tuple(p.to_array() for p in f),
            self.eps_reference,
        )  # fmt: skip


class PPCParams(StrictModel):
    """Conventional PPC (eqs. 4, 8, 9: fixed funnel, no AAC, no reset) + the same ISMC."""

    common: ISMCCommon = ISMCCommon()
    outer: OuterLoopGains = OuterLoopGains()
    inner: InnerLoopGains = InnerLoopGains()
    funnel_alpha: ConventionalPPCParams = Field(default_factory=default_conventional_funnel)
    funnel_beta: ConventionalPPCParams = Field(default_factory=default_conventional_funnel)
    funnel_mu: ConventionalPPCParams = Field(default_factory=default_conventional_funnel)

    @classmethod
    def search_space(cls) -> tuple[SearchDim, ...]:
        """Tunable parameters: the same ISMC gains as NPPC's."""
        return _PPC_ISMC_SPACE

    def pack(self) -> NDArray[np.float64]:
        """Parameter array ``CP`` (layout ``IP_*`` of :mod:`ghvppc.control.ismc`)."""
        f = (self.funnel_alpha, self.funnel_beta, self.funnel_mu)
        return _pack_ismc(self.common, self.outer, self.inner, tuple(p.to_array() for p in f))


def _dsmc_outer() -> OuterLoopGains:
    return OuterLoopGains(
        c_o=(2.0, 2.0, 2.0),
        k1=(0.1 * _DEG, 0.1 * _DEG, 0.1 * _DEG),
        k2=(3.0, 3.0, 3.0),
        delta_sE=DELTA_SE_DEFAULT,
        phi=(0.1 * _DEG, 0.1 * _DEG, 0.1 * _DEG),
        imax=(2.0 * _DEG, 2.0 * _DEG, 2.0 * _DEG),
    )


class DSMCParams(StrictModel):
    """Dual-loop ISMC on the raw errors (eps = e); inner loop identical to NPPC's."""

    common: ISMCCommon = ISMCCommon()
    outer: OuterLoopGains = Field(default_factory=_dsmc_outer)
    inner: InnerLoopGains = InnerLoopGains()

    @classmethod
    def search_space(cls) -> tuple[SearchDim, ...]:
        """Tunable parameters: NPPC's gains, with k1 in rad/s (sigma_o is in rad here)."""
        return (
            SearchDim("outer.c_o", 0.02, 20.0, unit="1/s"),
            SearchDim("outer.k1", 0.01 * _DEG, 1.0 * _DEG, unit="rad/s"),
            SearchDim("outer.k2", 0.3, 30.0, unit="1/s"),
            *_PPC_ISMC_SPACE[3:],
        )

    def pack(self) -> NDArray[np.float64]:
        """Parameter array ``CP`` (layout ``IP_*`` of :mod:`ghvppc.control.ismc`)."""
        return _pack_ismc(self.common, self.outer, self.inner, None)


class PIDParams(StrictModel):
    """Cascaded PID gains.

    The default gains come from (docs/tuning.md, docs/controllers.md §7)::

        ghvppc tune paper-pitch-step,faithful-pitch-step -c pid --trials 600 --seed 0 --out pid

    (objective ``step-error``: error against the prefiltered command, best trial 343),
    rounded to 4 significant digits.
    """

    kp_angle: Vec3 = Field(default=(5.711, 5.711, 5.711), description="angle-loop P gain, 1/s")
    ki_angle: Vec3 = Field(default=(6.126, 6.126, 6.126), description="angle-loop I gain, 1/s^2")
    kd_angle: Vec3 = Field(default=(0.0, 0.0, 0.0), description="angle-loop D gain, 1")
    kp_rate: Vec3 = Field(default=(29.19, 29.19, 29.19), description="rate-loop P gain, 1/s")
    ki_rate: Vec3 = Field(default=(326.2, 326.2, 326.2), description="rate-loop I gain, 1/s^2")
    imax_angle: Vec3 = Field(default=(0.5, 0.5, 0.5), description="clamp of |Ki_a int e|, rad/s")
    imax_rate: Vec3 = Field(default=(5.0, 5.0, 5.0), description="clamp of |Ki_w int e_w|, rad/s^2")
    tau_derivative: float = Field(default=0.02, gt=0.0, le=1.0, description="D-term filter, s")
    feedforward: bool = Field(
        default=True, description="command-rate feedforward in the angle loop"
    )
    limit: float = Field(
        default=20.0 * _DEG, gt=0.0, le=math.pi / 2, description="deflection limit, rad"
    )
    rate_limit: float = Field(default=10.0, gt=0.0, description="deflection rate limit, rad/s")
    rcond_min: float = Field(default=1e-4, ge=0.0, lt=1.0)
    dls_damping: float = Field(default=1e-3, gt=0.0, lt=1.0)
    antiwindup: bool = True

    @model_validator(mode="after")
    def _check(self) -> PIDParams:
        for n in ("kp_angle", "ki_angle", "kd_angle", "kp_rate", "ki_rate"):
            _nonneg(getattr(self, n), n)
        _pos(self.imax_angle, "imax_angle")
        _pos(self.imax_rate, "imax_rate")
        return self

    @classmethod
    def search_space(cls) -> tuple[SearchDim, ...]:
        """Tunable gains: angle PI and rate PI (``kd_angle = 0``: the rate loop damps)."""
        return (
            SearchDim("kp_angle", 0.3, 30.0, unit="1/s"),
            SearchDim("ki_angle", 0.03, 100.0, unit="1/s^2"),
            SearchDim("kp_rate", 2.0, 200.0, unit="1/s"),
            SearchDim("ki_rate", 0.1, 1000.0, unit="1/s^2"),
        )

    def pack(self) -> NDArray[np.float64]:
        """Parameter array ``CP`` (layout ``QP_*`` of :mod:`ghvppc.control.pid`)."""
        values = {name: getattr(self, name) for name in _Q.PID_PARAMS.names}
        values["antiwindup"] = 1.0 if self.antiwindup else 0.0
        values["feedforward"] = 1.0 if self.feedforward else 0.0
        return _Q.PID_PARAMS.pack(values)

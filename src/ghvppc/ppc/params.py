"""Parameter objects and the float64 array layouts used by the compiled PPC kernels.

The per-step kernels (:mod:`ghvppc.ppc.reset`) take two small float64 arrays per
channel: a *parameter* array (read only) and a *state* array (mutated in place).
Their layouts are fixed by the integer index constants below, so that a controller
can keep the state inside its own state vector and slice it per channel.

Novel scheme (AAC funnel + PCR, paper §3.1)
-------------------------------------------
Parameter array, ``NP_SIZE`` entries (packed by :meth:`NovelPPCParams.to_array`):

======================  =====================================================
index                   meaning
======================  =====================================================
``NP_LAMBDA``           lambda, rate of g1 (overshoot-side bound), > 0
``NP_ETA``              eta, rate of g2 (error-side bound), > 0
``NP_ZETA``             zeta; g1(inf) = zeta/lambda, > 0
``NP_XI``               xi; g2(inf) = xi/eta, > 0
``NP_G01``              g01 = g1(0), > 0
``NP_G02``              g02 = g2(0), > 0 (nominal; see ``NS_G02_EFF``)
``NP_Z0``               z0, AAC threshold (minimum |e0| used in s_c), > 0
``NP_A``                a, AAC sensitivity, > 0
``NP_KAPPA_MIN``        kappa clamp of the transform, in (0, 0.5)
``NP_CONTAIN_MARGIN``   m, relative containment margin at period start, >= 1e-9
``NP_TRIGGER_MARGIN``   PCR trigger band as a fraction of the funnel width,
                        in [0, 0.5)
``NP_AAC_RULE``         AAC error after a reset: 1 running peak, 0 reset instant
======================  =====================================================

State array, ``NS_SIZE`` entries (see :func:`ghvppc.ppc.reset.novel_state_new`):

======================  =====================================================
``NS_T0``               start time of the current convergence period (t_r = t - t0)
``NS_SC``               AAC factor s_c of the period (signed)
``NS_E0``               error at the start of the period
``NS_RESET_COUNT``      number of PCR resets so far (the initial period is not one)
``NS_LAST_RESET``       1.0 if the last update reset the funnel, else 0.0
``NS_G02_EFF``          g2(0) actually used in this period (>= g02)
``NS_PEAK_SEARCH``      1.0 while a period started by a reset follows the growing
                        |e| to its peak (``aac_rule = running_peak``), else 0.0
======================  =====================================================

Conventional scheme (eqs. 4, 8, 9)
----------------------------------
Parameter array, ``CP_SIZE`` entries: ``CP_RHO0``, ``CP_RHO_INF``, ``CP_L``,
``CP_M``, ``CP_KAPPA_MIN``.

State array, ``CS_SIZE`` entries: ``CS_T0`` (start time), ``CS_E0`` (e(0)),
``CS_KL``, ``CS_KU`` (eq. 4 gains), ``CS_OUTSIDE_COUNT`` (number of steps the raw
error was at/outside the funnel), ``CS_LAST_OUTSIDE`` (flag of the last step).

Step output tuple (both schemes)
--------------------------------
``OUT_EPS``, ``OUT_DEPS_DE``, ``OUT_DEPS_DT``, ``OUT_RHO_L``, ``OUT_RHO_U``,
``OUT_RESET``, ``OUT_OUTSIDE``; ``OUT_SIZE`` entries.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ghvppc._validation import reject_bools_for_numbers

__all__ = [
    "BOUND_CAP",
    "CP_KAPPA_MIN",
    "CP_L",
    "CP_M",
    "CP_RHO0",
    "CP_RHO_INF",
    "CP_SIZE",
    "CS_E0",
    "CS_KL",
    "CS_KU",
    "CS_LAST_OUTSIDE",
    "CS_OUTSIDE_COUNT",
    "CS_SIZE",
    "CS_T0",
    "ConventionalPPCParams",
    "NP_A",
    "NP_AAC_RULE",
    "NP_CONTAIN_MARGIN",
    "NP_ETA",
    "NP_G01",
    "NP_G02",
    "NP_KAPPA_MIN",
    "NP_LAMBDA",
    "NP_SIZE",
    "NP_TRIGGER_MARGIN",
    "NP_XI",
    "NP_Z0",
    "NP_ZETA",
    "NS_E0",
    "NS_G02_EFF",
    "NS_LAST_RESET",
    "NS_PEAK_SEARCH",
    "NS_RESET_COUNT",
    "NS_SC",
    "NS_SIZE",
    "NS_T0",
    "NovelPPCParams",
    "OUT_DEPS_DE",
    "OUT_DEPS_DT",
    "OUT_EPS",
    "OUT_OUTSIDE",
    "OUT_RESET",
    "OUT_RHO_L",
    "OUT_RHO_U",
    "OUT_SIZE",
]

# --------------------------------------------------------------------------- novel scheme
NP_LAMBDA = 0
NP_ETA = 1
NP_ZETA = 2
NP_XI = 3
NP_G01 = 4
NP_G02 = 5
NP_Z0 = 6
NP_A = 7
NP_KAPPA_MIN = 8
NP_CONTAIN_MARGIN = 9
NP_TRIGGER_MARGIN = 10
NP_AAC_RULE = 11
NP_SIZE = 12

NS_T0 = 0
NS_SC = 1
NS_E0 = 2
NS_RESET_COUNT = 3
NS_LAST_RESET = 4
NS_G02_EFF = 5
NS_PEAK_SEARCH = 6
NS_SIZE = 7

# --------------------------------------------------------------------------- conventional
CP_RHO0 = 0
CP_RHO_INF = 1
CP_L = 2
CP_M = 3
CP_KAPPA_MIN = 4
CP_SIZE = 5

CS_T0 = 0
CS_E0 = 1
CS_KL = 2
CS_KU = 3
CS_OUTSIDE_COUNT = 4
CS_LAST_OUTSIDE = 5
CS_SIZE = 6

# --------------------------------------------------------------------------- step output
OUT_EPS = 0
OUT_DEPS_DE = 1
OUT_DEPS_DT = 2
OUT_RHO_L = 3
OUT_RHO_U = 4
OUT_RESET = 5
OUT_OUTSIDE = 6
OUT_SIZE = 7

#: Upper limit of the data-driven initial bound g02_eff (keeps every bound and the
#: funnel width finite, so the transform never sees ``inf - inf``).
BOUND_CAP = 1e300

_MODEL_CONFIG = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False, validate_default=True)


#: Field order of the packed arrays (must match the ``NP_*`` / ``CP_*`` indices).
_NOVEL_ORDER = (
    "lam",
    "eta",
    "zeta",
    "xi",
    "g01",
    "g02",
    "z0",
    "a",
    "kappa_min",
    "containment_margin",
    "trigger_margin",
    "aac_rule",
)
#: ``aac_rule`` values and their packed codes (``NP_AAC_RULE``)
AAC_RULES: dict[str, float] = {"reset_instant": 0.0, "running_peak": 1.0}
_CONV_ORDER = ("rho0", "rho_inf", "l", "M", "kappa_min")


def _unpack(arr: ArrayLike, size: int, names: tuple[str, ...]) -> dict[str, Any]:
    a = np.asarray(arr, dtype=np.float64)
    if a.shape != (size,):
        raise ValueError(f"parameter array must have shape ({size},), got {a.shape}")
    return {name: float(a[i]) for i, name in enumerate(names)}


class NovelPPCParams(BaseModel):
    """Parameters of the novel (AAC + PCR) prescribed-performance scheme, eqs. (10)-(13).

    Parameters
    ----------
    lam : float
        lambda > 0, decay rate of g1, the bound on the overshoot side.
    eta : float
        eta > 0, decay rate of g2, the bound on the side of the initial error.
    zeta : float
        zeta > 0; g1 tends to zeta/lambda.
    xi : float
        xi > 0; g2 tends to xi/eta.
    g01 : float
        g1(0) > 0, overshoot allowance (before scaling by |s_c|).
    g02 : float
        g2(0) > 0, the "maximum allowable / empirical maximum" error.
    z0 : float
        z0 > 0, AAC threshold: |s_c| >= tanh(z0/a).
    a : float
        a > 0, AAC sensitivity.
    kappa_min : float
        Clamp of the normalised error kappa to [kappa_min, 1 - kappa_min]; in (0, 0.5).
    containment_margin : float
        m >= 1e-9 (so that 1 + m is distinguishable from 1 in float64): at the start of
        every convergence period the error-side initial bound is enlarged to
        ``g02_eff = max(g02, (1 + m)|e0|/|s_c|)``, so that the funnel contains e0.
    trigger_margin : float
        PCR fires when the error is within ``trigger_margin * (rho_U - rho_L)`` of a
        bound, or outside; 0 (default) means "at or outside the bounds". In [0, 0.5).
    aac_rule : {"running_peak", "reset_instant"}
        Error that sets the AAC factor of a period started by a PCR reset.
        ``"running_peak"`` (default; the paper's "finding the initial maximum error for
        the new convergence period"): while ``|e|`` keeps growing after the reset, the
        period is restarted at each new peak (``t0 := t``, ``e0 := e``, ``s_c``,
        ``g02_eff``; not counted as a reset), until ``|e|`` first stops growing.
        ``"reset_instant"``: the error at the reset instant.

    Notes
    -----
    Any constraint violation raises :class:`pydantic.ValidationError` (a ``ValueError``)
    naming the field and the allowed range.  The instance is frozen.
    """

    model_config = _MODEL_CONFIG

    @model_validator(mode="before")
    @classmethod
    def _no_bools_for_numbers(cls, data: Any) -> Any:
        return reject_bools_for_numbers(cls, data)

    lam: float = Field(gt=0.0, description="lambda: decay rate of g1 [1/s]")
    eta: float = Field(gt=0.0, description="eta: decay rate of g2 [1/s]")
    zeta: float = Field(gt=0.0, description="zeta: g1(inf) = zeta/lambda")
    xi: float = Field(gt=0.0, description="xi: g2(inf) = xi/eta")
    g01: float = Field(gt=0.0, description="g1(0), overshoot-side initial bound")
    g02: float = Field(gt=0.0, description="g2(0), error-side initial bound")
    z0: float = Field(gt=0.0, description="AAC threshold z0")
    a: float = Field(gt=0.0, description="AAC sensitivity a")
    kappa_min: float = Field(default=1e-9, gt=0.0, lt=0.5, description="kappa clamp")
    containment_margin: float = Field(
        default=0.05, ge=1e-9, description="relative margin of e0 inside the new funnel"
    )
    trigger_margin: float = Field(
        default=0.0, ge=0.0, lt=0.5, description="PCR trigger band (fraction of width)"
    )
    aac_rule: Literal["running_peak", "reset_instant"] = Field(
        default="running_peak",
        description="AAC error of a period started by a reset: running peak or reset instant",
    )

    def to_array(self) -> NDArray[np.float64]:
        """Pack into the float64 parameter array (layout ``NP_*``)."""
        vals = [getattr(self, n) for n in _NOVEL_ORDER]
        vals[NP_AAC_RULE] = AAC_RULES[self.aac_rule]
        return np.array(vals, dtype=np.float64)

    @classmethod
    def from_array(cls, arr: ArrayLike) -> NovelPPCParams:
        """Validate and unpack a parameter array produced by :meth:`to_array`."""
        kw = _unpack(arr, NP_SIZE, _NOVEL_ORDER)
        code = kw.pop("aac_rule")
        rule = next((k for k, v in AAC_RULES.items() if v == code), None)
        if rule is None:
            raise ValueError(f"aac_rule code must be one of {sorted(AAC_RULES.values())}")
        return cls(**kw, aac_rule=rule)

    @property
    def steady_state_g1(self) -> float:
        """g1(inf) = zeta/lambda (before scaling by |s_c|)."""
        return self.zeta / self.lam

    @property
    def steady_state_g2(self) -> float:
        """g2(inf) = xi/eta (before scaling by |s_c|)."""
        return self.xi / self.eta

    @property
    def steady_state_bound(self) -> float:
        """The paper's "maximum allowable steady-state error" min(zeta/lambda, xi/eta).

        The actual steady-state funnel is (-|s_c| zeta/lambda, |s_c| xi/eta) for
        s_c > 0 (mirrored for s_c < 0); this value times |s_c| is the half-width of the
        largest symmetric band it contains.
        """
        return min(self.steady_state_g1, self.steady_state_g2)


class ConventionalPPCParams(BaseModel):
    """Parameters of the conventional scheme: eq. (8) funnel and eq. (9) transform.

    Parameters
    ----------
    rho0 : float
        rho(0) > 0.
    rho_inf : float
        rho(inf) > 0.
    l : float
        Decay rate l > 0 of rho.
    M : float
        Overshoot index M in (0, 1] of eq. (4).
    kappa_min : float
        Clamp of the normalised error, in (0, 0.5) (see :mod:`ghvppc.ppc.transforms`).
    """

    model_config = _MODEL_CONFIG

    @model_validator(mode="before")
    @classmethod
    def _no_bools_for_numbers(cls, data: Any) -> Any:
        return reject_bools_for_numbers(cls, data)

    rho0: float = Field(gt=0.0, description="rho(0)")
    rho_inf: float = Field(gt=0.0, description="rho(inf)")
    l: float = Field(gt=0.0, description="decay rate of rho [1/s]")
    M: float = Field(gt=0.0, le=1.0, description="overshoot index of eq. (4)")
    kappa_min: float = Field(default=1e-9, gt=0.0, lt=0.5, description="kappa clamp")

    def to_array(self) -> NDArray[np.float64]:
        """Pack into the float64 parameter array (layout ``CP_*``)."""
        return np.array([getattr(self, n) for n in _CONV_ORDER], dtype=np.float64)

    @classmethod
    def from_array(cls, arr: ArrayLike) -> ConventionalPPCParams:
        """Validate and unpack a parameter array produced by :meth:`to_array`."""
        return cls(**_unpack(arr, CP_SIZE, _CONV_ORDER))

"""Parameter objects and the float64 array layouts used by the compiled PPC kernels.

The per-step kernels (:mod:`ghvppc.ppc.reset`) take two small float64 arrays per
channel: a *parameter* array (read only) and a *state* array (mutated in place).
Their layouts are fixed by the integer index constants below, so that a controller
can keep the state inside its own state vector and slice it per channel.

The layouts (:data:`NOVEL_PARAMS`, :data:`NOVEL_STATE`, :data:`CONV_PARAMS`,
:data:`CONV_STATE`, the step output :data:`STEP_OUTPUT` and the outputs of the
vectorised helpers) are declared once below (:mod:`ghvppc._layout`); their tables are
in ``docs/ppc.md``, written from the declarations by ``python tools/layouts.py``.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ghvppc._layout import Layout, entry
from ghvppc._validation import reject_non_numbers

__all__ = [
    "NOVEL_PARAMS",
    "NOVEL_STATE",
    "CONV_PARAMS",
    "CONV_STATE",
    "STEP_OUTPUT",
    "TRANSFORM_OUTPUT",
    "BOUND_PAIR",
    "TO_EPS",
    "TO_DEPS_DE",
    "TO_DEPS_DT",
    "TO_OUTSIDE",
    "N_TO",
    "BP_LO",
    "BP_LO_DOT",
    "BP_HI",
    "BP_HI_DOT",
    "N_BP",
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
#: parameter array of the novel scheme (packed by :meth:`NovelPPCParams.to_array`; the
#: names are the model's fields)
NOVEL_PARAMS = Layout(
    "novel PPC parameters",
    [
        entry("NP_LAMBDA", "lam", "1/s", "lambda, rate of g1 (overshoot-side bound), > 0"),
        entry("NP_ETA", "eta", "1/s", "eta, rate of g2 (error-side bound), > 0"),
        entry("NP_ZETA", "zeta", "rad/s", "zeta; g1(inf) = zeta/lambda, > 0"),
        entry("NP_XI", "xi", "rad/s", "xi; g2(inf) = xi/eta, > 0"),
        entry("NP_G01", "g01", "rad", "g01 = g1(0), > 0"),
        entry("NP_G02", "g02", "rad", "g02 = g2(0), > 0 (nominal; see NS_G02_EFF)"),
        entry("NP_Z0", "z0", "rad", "z0, AAC threshold (minimum |e0| used in s_c), > 0"),
        entry("NP_A", "a", "rad", "a, AAC sensitivity, > 0"),
        entry("NP_KAPPA_MIN", "kappa_min", "1", "kappa clamp of the transform, in (0, 0.5)"),
        entry(
            "NP_CONTAIN_MARGIN",
            "containment_margin",
            "1",
            "m, relative containment margin at period start, >= 1e-9",
        ),
        entry(
            "NP_TRIGGER_MARGIN",
            "trigger_margin",
            "1",
            "PCR trigger band as a fraction of the funnel width, in [0, 0.5)",
        ),
        entry(
            "NP_AAC_RULE",
            "aac_rule",
            "1",
            "AAC error after a reset: 1 running peak, 0 reset instant",
        ),
    ],
    size_const="NP_SIZE",
)
# <layout NOVEL_PARAMS>
NP_LAMBDA = 0  # lam [1/s]
NP_ETA = 1  # eta [1/s]
NP_ZETA = 2  # zeta [rad/s]
NP_XI = 3  # xi [rad/s]
NP_G01 = 4  # g01 [rad]
NP_G02 = 5  # g02 [rad]
NP_Z0 = 6  # z0 [rad]
NP_A = 7  # a [rad]
NP_KAPPA_MIN = 8  # kappa_min [1]
NP_CONTAIN_MARGIN = 9  # containment_margin [1]
NP_TRIGGER_MARGIN = 10  # trigger_margin [1]
NP_AAC_RULE = 11  # aac_rule [1]
NP_SIZE = 12  # floats in novel PPC parameters
# </layout>
NOVEL_PARAMS.verify(globals())

#: channel state of the novel scheme (see :func:`ghvppc.ppc.reset.novel_state_new`)
NOVEL_STATE = Layout(
    "novel PPC state",
    [
        entry("NS_T0", "t0", "s", "start time of the current convergence period (t_r = t - t0)"),
        entry("NS_SC", "s_c", "1", "AAC factor s_c of the period (signed)"),
        entry("NS_E0", "e0", "rad", "error at the start of the period"),
        entry(
            "NS_RESET_COUNT",
            "reset_count",
            "1",
            "number of PCR resets so far (the initial period is not one)",
        ),
        entry(
            "NS_LAST_RESET", "last_reset", "1", "1.0 if the last update reset the funnel, else 0.0"
        ),
        entry("NS_G02_EFF", "g02_eff", "rad", "g2(0) actually used in this period (>= g02)"),
        entry(
            "NS_PEAK_SEARCH",
            "peak_search",
            "1",
            "1.0 while a period started by a reset follows the growing |e| to its peak "
            "(aac_rule = running_peak), else 0.0",
        ),
    ],
    size_const="NS_SIZE",
)
# <layout NOVEL_STATE>
NS_T0 = 0  # t0 [s]
NS_SC = 1  # s_c [1]
NS_E0 = 2  # e0 [rad]
NS_RESET_COUNT = 3  # reset_count [1]
NS_LAST_RESET = 4  # last_reset [1]
NS_G02_EFF = 5  # g02_eff [rad]
NS_PEAK_SEARCH = 6  # peak_search [1]
NS_SIZE = 7  # floats in novel PPC state
# </layout>
NOVEL_STATE.verify(globals())

# --------------------------------------------------------------------------- conventional
CONV_PARAMS = Layout(
    "conventional PPC parameters",
    [
        entry("CP_RHO0", "rho0", "rad", "rho(0) of the eq. (8) funnel"),
        entry("CP_RHO_INF", "rho_inf", "rad", "rho(inf)"),
        entry("CP_L", "l", "1/s", "decay rate of rho"),
        entry("CP_M", "M", "1", "overshoot index of eq. (4), in (0, 1]"),
        entry("CP_KAPPA_MIN", "kappa_min", "1", "kappa clamp of the transform"),
    ],
    size_const="CP_SIZE",
)
# <layout CONV_PARAMS>
CP_RHO0 = 0  # rho0 [rad]
CP_RHO_INF = 1  # rho_inf [rad]
CP_L = 2  # l [1/s]
CP_M = 3  # M [1]
CP_KAPPA_MIN = 4  # kappa_min [1]
CP_SIZE = 5  # floats in conventional PPC parameters
# </layout>
CONV_PARAMS.verify(globals())

CONV_STATE = Layout(
    "conventional PPC state",
    [
        entry("CS_T0", "t0", "s", "start time"),
        entry("CS_E0", "e0", "rad", "e(0)"),
        entry("CS_KL", "k_l", "1", "eq. (4) gain of the lower bound"),
        entry("CS_KU", "k_u", "1", "eq. (4) gain of the upper bound"),
        entry(
            "CS_OUTSIDE_COUNT",
            "outside_count",
            "1",
            "steps the raw error was at/outside the funnel",
        ),
        entry("CS_LAST_OUTSIDE", "last_outside", "1", "1.0 if the last step was at/outside"),
    ],
    size_const="CS_SIZE",
)
# <layout CONV_STATE>
CS_T0 = 0  # t0 [s]
CS_E0 = 1  # e0 [rad]
CS_KL = 2  # k_l [1]
CS_KU = 3  # k_u [1]
CS_OUTSIDE_COUNT = 4  # outside_count [1]
CS_LAST_OUTSIDE = 5  # last_outside [1]
CS_SIZE = 6  # floats in conventional PPC state
# </layout>
CONV_STATE.verify(globals())

# --------------------------------------------------------------------------- step output
#: the tuple a step kernel returns (both schemes; ``novel_run``/``conventional_run`` rows)
STEP_OUTPUT = Layout(
    "PPC step output",
    [
        entry("OUT_EPS", "eps", "1", "transformed error"),
        entry("OUT_DEPS_DE", "deps_de", "1/rad", "d eps / d e"),
        entry("OUT_DEPS_DT", "deps_dt", "1/s", "partial d eps / d t"),
        entry("OUT_RHO_L", "rho_l", "rad", "lower bound"),
        entry("OUT_RHO_U", "rho_u", "rad", "upper bound"),
        entry("OUT_RESET", "reset", "1", "1.0 at a PCR reset"),
        entry("OUT_OUTSIDE", "outside", "1", "1.0 when the error is at or outside the bounds"),
    ],
    size_const="OUT_SIZE",
)
# <layout STEP_OUTPUT>
OUT_EPS = 0  # eps [1]
OUT_DEPS_DE = 1  # deps_de [1/rad]
OUT_DEPS_DT = 2  # deps_dt [1/s]
OUT_RHO_L = 3  # rho_l [rad]
OUT_RHO_U = 4  # rho_u [rad]
OUT_RESET = 5  # reset [1]
OUT_OUTSIDE = 6  # outside [1]
OUT_SIZE = 7  # floats in PPC step output
# </layout>
STEP_OUTPUT.verify(globals())

#: rows of the vectorised transforms' output (:func:`ghvppc.ppc.transforms.evaluate_t2`, ``_t1``)
TRANSFORM_OUTPUT = Layout(
    "transform output",
    [
        entry("TO_EPS", "eps", "1", "transformed error"),
        entry("TO_DEPS_DE", "deps_de", "1/rad", "d eps / d e"),
        entry("TO_DEPS_DT", "deps_dt", "1/s", "partial d eps / d t"),
        entry("TO_OUTSIDE", "outside", "1", "1.0 when the error is at or outside the bounds"),
    ],
    size_const="N_TO",
)
# <layout TRANSFORM_OUTPUT>
TO_EPS = 0  # eps [1]
TO_DEPS_DE = 1  # deps_de [1/rad]
TO_DEPS_DT = 2  # deps_dt [1/s]
TO_OUTSIDE = 3  # outside [1]
N_TO = 4  # floats in transform output
# </layout>
TRANSFORM_OUTPUT.verify(globals())

#: rows of the vectorised funnel helpers' output: a pair of bounds and their rates
#: (``g1, g1', g2, g2'`` or ``rho_L, rho_L', rho_U, rho_U'``)
BOUND_PAIR = Layout(
    "bound pair",
    [
        entry("BP_LO", "lower", "rad", "first bound (g1 or rho_L)"),
        entry("BP_LO_DOT", "lower_dot", "rad/s", "its time derivative"),
        entry("BP_HI", "upper", "rad", "second bound (g2 or rho_U)"),
        entry("BP_HI_DOT", "upper_dot", "rad/s", "its time derivative"),
    ],
    size_const="N_BP",
)
# <layout BOUND_PAIR>
BP_LO = 0  # lower [rad]
BP_LO_DOT = 1  # lower_dot [rad/s]
BP_HI = 2  # upper [rad]
BP_HI_DOT = 3  # upper_dot [rad/s]
N_BP = 4  # floats in bound pair
# </layout>
BOUND_PAIR.verify(globals())

#: Upper limit of the data-driven initial bound g02_eff (keeps every bound and the
#: funnel width finite, so the transform never sees ``inf - inf``).
BOUND_CAP = 1e300

_MODEL_CONFIG = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False, validate_default=True)


#: field order of the packed arrays: the layouts' entry names
_NOVEL_ORDER = NOVEL_PARAMS.names
#: ``aac_rule`` values and their packed codes (``NP_AAC_RULE``)
AAC_RULES: dict[str, float] = {"reset_instant": 0.0, "running_peak": 1.0}
_CONV_ORDER = CONV_PARAMS.names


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
    def _only_numbers_for_numbers(cls, data: Any) -> Any:
        return reject_non_numbers(cls, data)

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
    def _only_numbers_for_numbers(cls, data: Any) -> Any:
        return reject_non_numbers(cls, data)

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

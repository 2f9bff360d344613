"""The scenario model: one experiment as validated, frozen data.

A scenario is a TOML file (packaged ones live next to this module) validated
into :class:`Scenario`.  Everything a run needs is in it: the true plant
(:class:`~ghvppc.vehicle.params.PlantParams`, including the aero variant,
actuators, deterministic uncertainty and disturbances), the seeded random
structural deviation, the initial condition (trimmed), the integration
settings, the command profile (degrees at I/O, radians inside), the controllers
to compare and, for a shock study, the list of shock amplitudes (a *sweep*: the
scenario runs once per amplitude).
"""

from __future__ import annotations

import bisect
import math
import re
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, field_validator, model_validator

from ghvppc._validation import StrictModel
from ghvppc.vehicle.params import DisturbanceEvent, PlantParams

__all__ = [
    "CHANNELS",
    "CommandProfile",
    "HealthLimits",
    "InitialCondition",
    "RandomUncertainty",
    "Scenario",
    "ShockSweep",
    "sweep_label",
]

#: command channels, in the order of the compiled command table
CHANNELS: tuple[str, str, str] = ("alpha", "beta", "mu")
#: sanity limits of the command values (deg) per channel
_CMD_LIMIT_DEG: dict[str, float] = {"alpha": 40.0, "beta": 20.0, "mu": 90.0}
#: shortest interval between two breakpoints of the compiled table, s
_JUMP_EPS = 1e-9

Breakpoints = tuple[tuple[float, float], ...]


class InitialCondition(StrictModel):
    """Initial flight condition; the deflections come from :func:`~ghvppc.vehicle.trim.trim`."""

    V: float = Field(default=4590.0, gt=500.0, le=8000.0, description="airspeed, m/s")
    h: float = Field(default=33000.0, ge=1000.0, le=86000.0, description="altitude, m")
    alpha_deg: float = Field(default=0.0, ge=-10.0, le=40.0, description="angle of attack, deg")
    beta_deg: float = Field(default=0.0, ge=-20.0, le=20.0, description="sideslip, deg")
    mu_deg: float = Field(default=0.0, ge=-90.0, le=90.0, description="velocity bank angle, deg")
    gamma_deg: float = Field(default=0.0, ge=-30.0, le=30.0, description="flight-path angle, deg")
    chi_deg: float = Field(default=0.0, ge=-180.0, le=180.0, description="heading, deg")
    p: float = Field(default=0.0, ge=-1.0, le=1.0, description="roll rate, rad/s")
    q: float = Field(default=0.0, ge=-1.0, le=1.0, description="pitch rate, rad/s")
    r: float = Field(default=0.0, ge=-1.0, le=1.0, description="yaw rate, rad/s")
    trim: bool = Field(default=True, description="start from the trim deflections (else zero)")


class RandomUncertainty(StrictModel):
    """Seeded random deviations drawn at build time, added to ``plant.uncertainty``.

    ``structural_spread`` gives the paper's ``m (1 + 0.2 r)``, ``J (1 + 0.2 r)``
    with ``r ~ U(-1, 1)`` drawn (mass, Jx, Jy, Jz order) from
    ``numpy.random.default_rng(seed)``; the draws are added to the constant
    part of the corresponding perturbations.
    """

    structural_spread: float = Field(default=0.0, ge=0.0, le=0.5)


class HealthLimits(StrictModel):
    """Run termination limits (see :func:`ghvppc.simulate.loop.default_health`)."""

    max_alpha_deg: float = Field(default=60.0, gt=0.0, le=90.0)
    max_beta_deg: float = Field(default=30.0, gt=0.0, le=90.0)
    max_rate: float = Field(default=5.0, gt=0.0, le=50.0, description="max |p|, |q|, |r|, rad/s")
    min_velocity: float = Field(default=500.0, ge=0.0)
    min_altitude: float = Field(default=0.0, ge=-5000.0)
    max_altitude: float = Field(default=86000.0, le=86000.0)


class ShockSweep(StrictModel):
    """A disturbance shape whose amplitude is swept (one run per amplitude)."""

    channel: Literal["F_D", "F_Y", "F_L", "M_x", "M_y", "M_z"] = "M_y"
    kind: Literal["pulse", "step", "sine", "halfsine"] = "pulse"
    t0: float = Field(default=6.0, ge=0.0, description="start time, s")
    duration: float = Field(default=0.1, gt=0.0, le=100.0, description="active time, s")
    frequency: float = Field(default=0.0, ge=0.0, description="sine frequency, rad/s")
    amplitudes: tuple[float, ...] = Field(
        default=..., min_length=1, description="amplitudes, N m (moments) or N (forces)"
    )

    @field_validator("amplitudes")
    @classmethod
    def _check_amplitudes(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        for a in v:
            if not (math.isfinite(a) and abs(a) <= 1e10):
                raise ValueError(f"shock amplitude must be finite with |a| <= 1e10, got {a}")
        if len(set(v)) != len(v):
            raise ValueError("shock amplitudes must be distinct")
        return v

    def event(self, amplitude: float) -> DisturbanceEvent:
        """The disturbance event of one sweep point."""
        return DisturbanceEvent(
            channel=self.channel,
            kind=self.kind,
            t0=self.t0,
            duration=self.duration,
            amplitude=float(amplitude),
            frequency=self.frequency,
        )


def _check_breakpoints(channel: str, bps: Breakpoints) -> Breakpoints:
    if len(bps) < 1:
        raise ValueError(f"{channel}: at least one breakpoint [t, value] is needed")
    limit = _CMD_LIMIT_DEG[channel]
    prev_t = -math.inf
    repeats = 0
    for t, v in bps:
        if not (math.isfinite(t) and t >= 0.0):
            raise ValueError(f"{channel}: breakpoint times must be finite and >= 0, got {t}")
        if not (math.isfinite(v) and abs(v) <= limit):
            raise ValueError(f"{channel}: values must be within +-{limit} deg, got {v}")
        if t < prev_t:
            raise ValueError(f"{channel}: breakpoint times must be non-decreasing ({t} < {prev_t})")
        repeats = repeats + 1 if t == prev_t else 0
        if repeats > 1:
            raise ValueError(f"{channel}: at most two breakpoints may share a time (a jump)")
        prev_t = t
    return bps


def _eval_channel(bps: Breakpoints, t: float, side: int) -> float:
    """Value of a breakpoint list at ``t``: right limit (``side >= 0``) or left limit."""
    ts = [b[0] for b in bps]
    vs = [b[1] for b in bps]
    if side >= 0:
        i = bisect.bisect_right(ts, t) - 1  # last knot <= t
        if i < 0:
            return vs[0]
        if i == len(ts) - 1:
            return vs[-1]
        lo, hi = i, i + 1
    else:
        j = bisect.bisect_left(ts, t)  # first knot >= t
        if j == 0:
            return vs[0]
        if j == len(ts):
            return vs[-1]
        lo, hi = j - 1, j
    w = (t - ts[lo]) / (ts[hi] - ts[lo])
    return vs[lo] + w * (vs[hi] - vs[lo])


class CommandProfile(StrictModel):
    """Raw attitude commands as piecewise-linear breakpoints ``[t s, value deg]``.

    Two breakpoints at the same time make a jump (a step).  Before the first
    and after the last breakpoint the end values hold.  The commands pass
    through the first-order prefilter (``Scenario.prefilter_tau``) before
    reaching the controller.
    """

    alpha_deg: Breakpoints = ((0.0, 0.0),)
    beta_deg: Breakpoints = ((0.0, 0.0),)
    mu_deg: Breakpoints = ((0.0, 0.0),)

    @field_validator("alpha_deg", "beta_deg", "mu_deg")
    @classmethod
    def _check(cls, v: Breakpoints, info: Any) -> Breakpoints:
        return _check_breakpoints(info.field_name.removesuffix("_deg"), v)

    def channel(self, name: str) -> Breakpoints:
        """Breakpoints of one channel (``alpha``, ``beta`` or ``mu``), deg."""
        return getattr(self, f"{name}_deg")  # type: ignore[no-any-return]

    def value_deg(self, name: str, t: float) -> float:
        """Raw command of one channel at time ``t`` (right limit at a jump), deg."""
        return _eval_channel(self.channel(name), t, +1)

    def table(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The compiled table: times ``(n,)`` strictly increasing, values ``(n, 3)`` rad.

        A jump at ``T`` becomes the two breakpoints ``T - 1e-9`` (left value)
        and ``T`` (right value).
        """
        knots: set[float] = set()
        jumps: set[float] = set()
        for ch in CHANNELS:
            bps = self.channel(ch)
            for i, (t, _v) in enumerate(bps):
                knots.add(float(t))
                if i > 0 and bps[i - 1][0] == t:
                    jumps.add(float(t))
        rows: list[tuple[float, list[float]]] = []
        for t in sorted(knots):
            if t in jumps:
                left = [math.radians(_eval_channel(self.channel(c), t, -1)) for c in CHANNELS]
                rows.append((t - _JUMP_EPS, left))
            right = [math.radians(_eval_channel(self.channel(c), t, +1)) for c in CHANNELS]
            rows.append((t, right))
        times = np.array([r[0] for r in rows], dtype=np.float64)
        values = np.array([r[1] for r in rows], dtype=np.float64).reshape(-1, 3)
        keep = np.concatenate([[True], np.diff(times) > 0.0])
        return times[keep], values[keep]

    def steps(self) -> list[tuple[str, float, float]]:
        """Jumps of the profile as ``(channel, time s, size deg)``."""
        out: list[tuple[str, float, float]] = []
        for ch in CHANNELS:
            bps = self.channel(ch)
            for i in range(1, len(bps)):
                if bps[i][0] == bps[i - 1][0] and bps[i][1] != bps[i - 1][1]:
                    out.append((ch, float(bps[i][0]), float(bps[i][1] - bps[i - 1][1])))
        return out


_NAME_RE = re.compile(r"[a-z0-9][a-z0-9._-]*")


class Scenario(StrictModel):
    """One experiment of the paper (or a user's), as data.

    Attributes
    ----------
    name : str
        Identifier (lower case, digits, ``-``, ``_``, ``.``).
    family : str
        ``paper`` (the author's alpha scaling), ``faithful`` (the database as
        published) or ``user``.
    kind : {"step", "shock", "reentry", "other"}
        Which claims of §4 the scenario tests.
    description : str
        One line.
    notes : str
        Free text: the reasoning behind the numbers.
    paper_figures : str
        The paper's figures this scenario regenerates.
    plant : PlantParams
        The true plant: vehicle, actuators, aero variant, Earth model,
        deterministic uncertainty, disturbances.
    random_uncertainty : RandomUncertainty
        Seeded random structural deviation, added to ``plant.uncertainty``.
    initial : InitialCondition
        Trimmed initial condition.
    duration, dt : float
        Final time and fixed step, s.
    integrator : str
        Butcher tableau (``rk4``, ``rk38``, ``heun``, ``euler``).
    prefilter_tau : float
        Command prefilter time constant, s (0 disables).
    output_decimation : int
        Keep every n-th sample in the result.
    commands : CommandProfile
        Raw command breakpoints, deg.
    controllers : tuple of str
        Controllers to run (registry names).
    controller_params : dict
        Per-controller parameter overrides, ``{name: {param: value}}``.
    seed : int
        Seed of every random draw of the scenario.
    shock : ShockSweep, optional
        Swept disturbance (the scenario runs once per amplitude).
    health : HealthLimits
        Termination limits.
    """

    name: str = Field(..., min_length=1, max_length=80)
    family: Literal["paper", "faithful", "user"] = "user"
    kind: Literal["step", "shock", "reentry", "other"] = "other"
    description: str = Field(..., min_length=1, max_length=200)
    notes: str = ""
    paper_figures: str = ""
    plant: PlantParams = Field(default_factory=PlantParams)  # type: ignore[arg-type]
    random_uncertainty: RandomUncertainty = Field(default_factory=RandomUncertainty)
    initial: InitialCondition = Field(default_factory=InitialCondition)
    duration: float = Field(..., gt=0.0, le=2000.0, description="final time, s")
    dt: float = Field(default=0.005, gt=0.0, le=0.1, description="fixed step, s")
    integrator: Literal["rk4", "rk38", "heun", "euler"] = "rk4"
    prefilter_tau: float = Field(
        default=0.3, ge=0.0, le=10.0, description="prefilter time constant, s"
    )
    output_decimation: int = Field(default=1, ge=1, le=1000)
    commands: CommandProfile = Field(default_factory=CommandProfile)
    controllers: tuple[str, ...] = Field(..., min_length=1)
    controller_params: dict[str, dict[str, Any]] = Field(default_factory=dict)
    seed: int = Field(default=0, ge=0, le=2**63 - 1)
    shock: ShockSweep | None = None
    health: HealthLimits = Field(default_factory=HealthLimits)

    @field_validator("name")
    @classmethod
    def _check_name(cls, v: str) -> str:
        if not _NAME_RE.fullmatch(v):
            raise ValueError(f"scenario name must match {_NAME_RE.pattern}, got {v!r}")
        return v

    @field_validator("description")
    @classmethod
    def _one_line(cls, v: str) -> str:
        if "\n" in v.strip():
            raise ValueError("description must be one line")
        return v.strip()

    @field_validator("controllers")
    @classmethod
    def _known_controllers(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        from ghvppc._validation import closest
        from ghvppc.scenarios.controllers import check_controller_ref, known_controller_names

        if len(set(v)) != len(v):
            raise ValueError(f"controllers must be distinct, got {list(v)}")
        known = known_controller_names()
        for name in v:
            if name not in known:
                why = check_controller_ref(name) if ":" in name else "unknown"
                if why is None:
                    continue
                if ":" in name:
                    raise ValueError(why)
                raise ValueError(
                    f"unknown controller {name!r}{closest(name, known)} "
                    f"(available: {', '.join(known)}, or a spec file.py:Name / module:Name)"
                )
        return v

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        if self.dt * 10 > self.duration:
            raise ValueError(f"duration ({self.duration} s) must be at least 10 steps of dt")
        from ghvppc._validation import closest
        from ghvppc.control.registry import entry_point_names
        from ghvppc.scenarios.controllers import check_controller_ref, known_controller_names

        known = known_controller_names()
        builtin = set(known) - set(entry_point_names())
        for name, options in self.controller_params.items():
            if name in builtin:
                continue
            if name in known or ":" in name:  # a plugin: its class is called with options
                why = check_controller_ref(name, options)
                if why is not None:
                    raise ValueError(f"controller_params: {why}")
                continue
            raise ValueError(
                f"controller_params has unknown controller {name!r}{closest(name, known)}"
            )
        if self.shock is not None and self.shock.t0 >= self.duration:
            raise ValueError(
                f"shock.t0 ({self.shock.t0} s) must be before duration ({self.duration} s)"
            )
        return self

    # ------------------------------------------------------------------ helpers
    @property
    def is_sweep(self) -> bool:
        """True when the scenario runs once per shock amplitude."""
        return self.shock is not None

    def sweep_values(self) -> tuple[float | None, ...]:
        """The sweep points (``(None,)`` for a single-run scenario)."""
        return self.shock.amplitudes if self.shock is not None else (None,)


def sweep_label(value: float | None) -> str:
    """Folder name of one sweep point: ``shock_<amplitude in MN m>MNm`` (empty if none)."""
    if value is None:
        return ""
    return f"shock_{value / 1e6:g}MNm"

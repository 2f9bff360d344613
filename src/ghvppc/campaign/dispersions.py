"""Dispersions: probability distributions over dotted scenario keys, as validated data.

A dispersion file is TOML::

    name = "paper-reentry"
    description = "Paper §4.2: mass and inertias +-20 %, uniform, independent"

    [[parameter]]
    name = "mass"                               # column ``draw.mass`` of the run table
    key = "plant.uncertainty.mass.constant"     # or keys = [...] (one draw, several keys)
    distribution = "uniform"                    # uniform | normal | truncnormal | constant
    low = -0.2
    high = 0.2
    mode = "set"                                # set (default) | add | scale

``mode = "set"`` replaces the scenario value by the draw, ``add`` adds the draw
to the scenario value and ``scale`` multiplies it.  The pseudo-key
``shock.amplitude`` is the swept shock amplitude of a shock scenario (its
``sweep_value``).  Parameters are drawn in file order, each from the run's own
generator (:mod:`ghvppc.campaign.draws`), exactly one underlying variate per
parameter.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, ValidationError, field_validator, model_validator

from ghvppc._validation import StrictModel, closest

__all__ = [
    "SHOCK_AMPLITUDE_KEY",
    "Constant",
    "DispersionError",
    "DispersionSet",
    "Normal",
    "Parameter",
    "TruncatedNormal",
    "Uniform",
    "check_keys",
    "check_support",
    "dispersion_names",
    "get_path",
    "load_dispersions",
]

#: pseudo-key: the amplitude of a shock scenario's swept disturbance (``sweep_value``)
SHOCK_AMPLITUDE_KEY = "shock.amplitude"


class DispersionError(ValueError):
    """A dispersion file could not be found, parsed or validated (one-line message)."""


class _Dist(StrictModel):
    """Common fields of every parameter entry."""

    name: str = Field(..., min_length=1, max_length=60, pattern=r"^[A-Za-z0-9_.\-]+$")
    key: str | None = Field(None, description="one dotted scenario key")
    keys: tuple[str, ...] = Field((), description="several dotted keys sharing one draw")
    mode: Literal["set", "add", "scale"] = "set"

    @model_validator(mode="after")
    def _one_target(self) -> _Dist:
        if (self.key is None) == (len(self.keys) == 0):
            raise ValueError("give exactly one of 'key' or 'keys'")
        for k in self.targets:
            if not k or any(not p for p in k.split(".")):
                raise ValueError(f"invalid dotted key {k!r}")
        if len(set(self.targets)) != len(self.targets):
            raise ValueError("keys must be distinct")
        return self

    @property
    def targets(self) -> tuple[str, ...]:
        """The dotted keys this draw is applied to."""
        return (self.key,) if self.key is not None else self.keys

    def draw(self, rng: np.random.Generator) -> float:  # pragma: no cover - abstract
        """One variate from ``rng``."""
        raise NotImplementedError

    def support_ends(self) -> tuple[float, ...]:
        """The extreme values a draw can take (none for an unbounded distribution)."""
        return ()

    def override(self, v: float, base: Mapping[str, Any]) -> dict[str, float]:
        """``{key: value}`` of the scenario keys for the drawn value ``v`` (its ``mode``)."""
        out: dict[str, float] = {}
        for key in self.targets:
            if self.mode == "set":
                out[key] = v
            else:
                b = float(get_path(base, key))
                out[key] = b + v if self.mode == "add" else b * v
        return out


def _finite(v: float, what: str) -> float:
    if not math.isfinite(v):
        raise ValueError(f"{what} must be finite, got {v}")
    return v


class Uniform(_Dist):
    """Uniform on ``[low, high)``."""

    distribution: Literal["uniform"]
    low: float
    high: float

    @model_validator(mode="after")
    def _order(self) -> Uniform:
        _finite(self.low, "low")
        _finite(self.high, "high")
        if not self.low < self.high:
            raise ValueError(f"uniform needs low < high, got low={self.low}, high={self.high}")
        return self

    def draw(self, rng: np.random.Generator) -> float:
        """One variate: ``rng.uniform(low, high)``."""
        return float(rng.uniform(self.low, self.high))

    def support_ends(self) -> tuple[float, ...]:
        """``low`` and the largest float below ``high`` (the interval is half-open)."""
        return (self.low, float(np.nextafter(self.high, self.low)))


class Normal(_Dist):
    """Normal with ``mean`` and standard deviation ``std``."""

    distribution: Literal["normal"]
    mean: float = 0.0
    std: float = Field(..., gt=0.0)

    @field_validator("mean", "std")
    @classmethod
    def _fin(cls, v: float) -> float:
        return _finite(v, "mean and std")

    def draw(self, rng: np.random.Generator) -> float:
        """One variate: ``rng.normal(mean, std)``."""
        return float(rng.normal(self.mean, self.std))


class TruncatedNormal(_Dist):
    """Normal(``mean``, ``std``) restricted to ``[low, high]`` (inverse-CDF sampling)."""

    distribution: Literal["truncnormal"]
    mean: float = 0.0
    std: float = Field(..., gt=0.0)
    low: float
    high: float

    @model_validator(mode="after")
    def _order(self) -> TruncatedNormal:
        for v, what in ((self.mean, "mean"), (self.std, "std"), (self.low, "low")):
            _finite(v, what)
        _finite(self.high, "high")
        if not self.low < self.high:
            raise ValueError(f"truncnormal needs low < high, got low={self.low}, high={self.high}")
        from scipy.special import ndtr

        a = (self.low - self.mean) / self.std
        b = (self.high - self.mean) / self.std
        if float(ndtr(b) - ndtr(a)) < 1e-12:
            raise ValueError("truncnormal interval [low, high] has (numerically) zero mass")
        return self

    def draw(self, rng: np.random.Generator) -> float:
        """One variate by the inverse CDF of one ``rng.uniform()``."""
        from scipy.special import ndtr, ndtri

        a = (self.low - self.mean) / self.std
        b = (self.high - self.mean) / self.std
        pa, pb = float(ndtr(a)), float(ndtr(b))
        u = float(rng.uniform())
        x = self.mean + self.std * float(ndtri(pa + u * (pb - pa)))
        return min(max(x, self.low), self.high)

    def support_ends(self) -> tuple[float, ...]:
        """``low`` and ``high`` (a draw is clipped to them)."""
        return (self.low, self.high)


class Constant(_Dist):
    """Not random: always ``value`` (still consumes one variate, so later draws do not move)."""

    distribution: Literal["constant"]
    value: float

    @field_validator("value")
    @classmethod
    def _fin(cls, v: float) -> float:
        return _finite(v, "value")

    def draw(self, rng: np.random.Generator) -> float:
        """``value`` (one ``rng.uniform()`` is consumed and discarded)."""
        rng.uniform()
        return float(self.value)

    def support_ends(self) -> tuple[float, ...]:
        """``value``."""
        return (self.value,)


Parameter = Annotated[
    Uniform | Normal | TruncatedNormal | Constant, Field(discriminator="distribution")
]


class DispersionSet(StrictModel):
    """A named set of dispersed parameters.

    Attributes
    ----------
    name : str
        Identifier.
    description : str
        One line.
    notes : str
        Free text.
    keep_scenario_random : bool
        Keep the scenario's own seeded random structural deviation
        (``random_uncertainty``).  Default ``False``: the campaign sets
        ``random_uncertainty.structural_spread = 0`` so that only this file
        disperses the plant.
    parameter : tuple of Parameter
        The dispersed parameters, drawn in this order.
    """

    name: str = Field(..., min_length=1, max_length=80)
    description: str = Field("", max_length=300)
    notes: str = ""
    keep_scenario_random: bool = False
    parameter: tuple[Parameter, ...] = ()

    @model_validator(mode="after")
    def _unique(self) -> DispersionSet:
        names = [p.name for p in self.parameter]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"parameter names must be distinct, repeated: {dup}")
        keys = [k for p in self.parameter for k in p.targets]
        dupk = sorted({k for k in keys if keys.count(k) > 1})
        if dupk:
            raise ValueError(f"a key may be dispersed by one parameter only, repeated: {dupk}")
        return self

    @property
    def names(self) -> list[str]:
        """Parameter names in draw order."""
        return [p.name for p in self.parameter]

    def sample(self, rng: np.random.Generator) -> dict[str, float]:
        """One draw of every parameter, ``{name: value}`` in file order."""
        return {p.name: p.draw(rng) for p in self.parameter}

    def overrides(self, values: Mapping[str, float], base: Mapping[str, Any]) -> dict[str, float]:
        """Dotted-key overrides ``{key: value}`` for drawn ``values``.

        ``base`` is the scenario as plain data (``model_dump(mode="json")``),
        needed by the ``add`` and ``scale`` modes.
        """
        out: dict[str, float] = {}
        for p in self.parameter:
            out.update(p.override(float(values[p.name]), base))
        return out


# ----------------------------------------------------------------------------- keys
def get_path(data: Mapping[str, Any], key: str) -> Any:
    """Value at dotted ``key`` of nested dicts/lists; :class:`KeyError` with a hint if absent.

    The pseudo-key ``shock.amplitude`` resolves to the first amplitude of
    ``shock.amplitudes``.
    """
    if key == SHOCK_AMPLITUDE_KEY:
        shock = data.get("shock")
        if not isinstance(shock, Mapping) or not shock.get("amplitudes"):
            raise KeyError(f"{key!r}: the scenario has no shock sweep")
        return shock["amplitudes"][0]
    node: Any = data
    parts = key.split(".")
    for i, part in enumerate(parts):
        where = ".".join(parts[:i]) or "<scenario>"
        if isinstance(node, list | tuple):
            try:
                idx = int(part)
            except ValueError:
                raise KeyError(f"{key!r}: {part!r} is not a list index of {where!r}") from None
            if not -len(node) <= idx < len(node):
                raise KeyError(
                    f"{key!r}: index {idx} out of range ({where!r} has {len(node)} items)"
                ) from None
            node = node[idx]
        elif isinstance(node, Mapping):
            if part not in node:
                hint = closest(part, [str(k) for k in node])
                raise KeyError(f"unknown key {key!r}: {where!r} has no {part!r}{hint}")
            node = node[part]
        else:
            raise KeyError(f"{key!r}: {where!r} is not a table")
    return node


def check_keys(dispersions: DispersionSet, base: Mapping[str, Any]) -> None:
    """Check that every dispersed key names a numeric value of the scenario ``base``.

    Raises
    ------
    DispersionError
        One line naming the first bad key (with the closest valid one).
    """
    for p in dispersions.parameter:
        for key in p.targets:
            try:
                v = get_path(base, key)
            except KeyError as exc:
                raise DispersionError(
                    f"dispersion {dispersions.name!r}, parameter {p.name!r}: {exc.args[0]}"
                ) from None
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise DispersionError(
                    f"dispersion {dispersions.name!r}, parameter {p.name!r}: key {key!r} "
                    f"is not a number in the scenario (it is {type(v).__name__})"
                )


def check_support(
    dispersions: DispersionSet,
    base: Mapping[str, Any],
    validate: Callable[[dict[str, float]], object],
) -> None:
    """Check, before any run, that each parameter's extreme draws give a valid scenario.

    For every parameter with a bounded distribution (uniform, truncated normal,
    constant), each end of its support (:meth:`support_ends`) is applied alone to the
    scenario ``base`` (plain data, for the ``add`` and ``scale`` modes) and passed to
    ``validate`` (which raises ``ValueError`` for an invalid scenario).  A range that
    reaches outside a field's bounds (``mass`` factor below its limit, say) would
    otherwise fail run after run; a normal distribution's tails are unbounded and stay
    the runs' to report, as do limits that only a combination of parameters crosses.
    The swept shock amplitude (``shock.amplitude``) is the runs' to check too.

    Raises
    ------
    DispersionError
        One line naming the parameter, the end and the scenario's reason.
    """
    for p in dispersions.parameter:
        for v in p.support_ends():
            ov = p.override(v, base)
            ov.pop(SHOCK_AMPLITUDE_KEY, None)
            if not ov:
                continue
            try:
                validate(ov)
            except ValueError as exc:
                reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
                raise DispersionError(
                    f"dispersion {dispersions.name!r}, parameter {p.name!r}: a draw of {v:.6g} "
                    f"gives an invalid scenario ({reason})"
                ) from None


# ----------------------------------------------------------------------------- loading
def _package_dir() -> Path:
    return Path(str(resources.files("ghvppc.campaign")))


def dispersion_names() -> list[str]:
    """Names of the packaged dispersion files."""
    return sorted(p.stem for p in _package_dir().glob("*.toml"))


def dispersions_from_dict(data: Mapping[str, Any], source: str = "<dict>") -> DispersionSet:
    """Validate raw data; errors become one-line :class:`DispersionError`."""
    try:
        return DispersionSet.model_validate(dict(data))
    except ValidationError as exc:
        raise DispersionError(f"invalid dispersions {source}: {_format(exc, data)}") from None


def _param_label(params: Any, idx: Any) -> str:
    try:
        name = params[int(idx)].get("name")
    except (IndexError, TypeError, ValueError, AttributeError):
        name = None
    return f"parameter {idx} ({name!r})" if name else f"parameter {idx}"


def _format(exc: ValidationError, data: Mapping[str, Any]) -> str:
    """Like :func:`ghvppc._validation.format_validation_error`, per distribution model."""
    models: dict[str, type[StrictModel]] = {
        "uniform": Uniform,
        "normal": Normal,
        "truncnormal": TruncatedNormal,
        "constant": Constant,
    }
    raw = data.get("parameter")
    params = raw if isinstance(raw, list | tuple) else []
    lines = []
    for err in exc.errors():
        loc = tuple(err.get("loc", ()))
        inp = err.get("input")
        if err.get("type") == "extra_forbidden":
            key = str(loc[-1]) if loc else ""
            owner: type[StrictModel] = DispersionSet
            where = ""
            if len(loc) >= 4 and loc[0] == "parameter":
                owner = models.get(str(loc[2]), Uniform)
                where = f" in {_param_label(params, loc[1])}"
            hint = closest(key, owner.model_fields)
            allowed = ", ".join(owner.model_fields)
            lines.append(f"unknown key {key!r}{where}{hint} (allowed: {allowed})")
        elif err.get("type") in ("union_tag_invalid", "union_tag_not_found"):
            tag = inp.get("distribution") if isinstance(inp, Mapping) else None
            hint = closest(str(tag), models)
            what = f"unknown distribution {tag!r}" if tag is not None else "missing 'distribution'"
            lines.append(
                f"{_param_label(params, loc[1] if len(loc) > 1 else '?')}: {what}{hint} "
                f"(allowed: {', '.join(models)})"
            )
        else:
            where = ".".join(str(p) for p in loc) or "<root>"
            if len(loc) >= 2 and loc[0] == "parameter":
                where = _param_label(params, loc[1]) + (
                    f" field {'.'.join(str(p) for p in loc[3:])!r}" if len(loc) > 3 else ""
                )
            got = "" if isinstance(inp, dict | list) else f" (got {inp!r})"
            msg = str(err.get("msg", "invalid value")).removeprefix("Value error, ")
            lines.append(f"{where}: {msg}{got}")
    return "; ".join(lines)


def load_dispersions(ref: str | Path | Mapping[str, Any] | DispersionSet) -> DispersionSet:
    """Load a dispersion set by packaged name, TOML path, raw mapping or object.

    Raises
    ------
    DispersionError
        Unknown name (with the closest one), unreadable file, invalid TOML or
        invalid content (unknown keys get a close-match hint).
    """
    if isinstance(ref, DispersionSet):
        return ref
    if isinstance(ref, Mapping):
        return dispersions_from_dict(ref)
    path = Path(ref)
    s = str(ref)
    if not (isinstance(ref, Path) or s.endswith(".toml") or "/" in s or path.is_file()):
        path = _package_dir() / f"{s}.toml"
        if not path.is_file():
            names = dispersion_names()
            hint = closest(s, names)
            raise DispersionError(
                f"unknown dispersions {s!r}{hint} (packaged: {', '.join(names)}; or give a .toml)"
            )
    if not path.is_file():
        if path.exists():
            raise DispersionError(f"dispersion file {str(path)!r} is not a regular file")
        raise DispersionError(f"dispersion file {str(path)!r} does not exist")
    from ghvppc.scenarios.loader import ScenarioError, read_toml

    try:  # the scenario reader: size, encoding and nesting limits, one-line errors
        data = read_toml(path)
    except ScenarioError as exc:
        raise DispersionError(str(exc).replace("scenario file", "dispersion file")) from None
    return dispersions_from_dict(data, repr(str(path)))

"""Declarations of the packed float64 layouts (state, parameters, controller arrays, ...).

The compiled kernels take plain float64 arrays and index them with module-level
integer constants; numba freezes such globals into the machine code as literals, so
indexing costs nothing.  This module is where a layout is declared *once*, with the
name, unit and meaning of every entry, and everything else is derived from it:

* the index constants: :meth:`Layout.constants` gives them; the declaring module holds
  them as plain ``NAME = 12`` lines in a block written by ``python tools/layouts.py``
  (so mypy, ruff and a reader see literal ints) and calls :meth:`Layout.verify` on its
  own namespace at import, so a stale block fails at once, not in a kernel;
* ``pack`` / ``unpack`` between named values and the flat array;
* the names, units and long names of exported series (:meth:`Layout.columns`);
* the docs tables (:meth:`Layout.markdown`), written into ``docs/`` by the same tool
  between ``<!-- layout module:NAME -->`` and ``<!-- /layout -->`` markers.

A :class:`Layout` is a plain Python object: it never enters a kernel.  Kernels see
only the generated constants (``x[S_ALPHA]``, ``CP[IP_K1 + i]``), so a layout costs no
array view and no reference count in the hot loop.

Entries may span several consecutive floats (``size``): a per-channel triple
(``labels=("alpha", "beta", "mu")``) or a nested block (``block=`` another layout,
repeated ``size // block.size`` times).  ``start`` places a layout inside a larger
one (the actuator states start after the twelve rigid-body states);
:meth:`Layout.concat` joins such parts and checks that they abut.

See ``docs/architecture.md`` ("Packed layouts") and ``docs/extending.md``.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np
    from numpy.typing import ArrayLike, NDArray

__all__ = ["Entry", "Layout", "LayoutError", "entry"]

_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_CONST = re.compile(r"^[A-Z][A-Z0-9_]*$")

#: set by ``tools/layouts.py`` while it rewrites stale constant blocks (it must be able
#: to import a module whose block it is about to regenerate); nothing else sets it
REGENERATING = False


class LayoutError(ValueError):
    """A layout declaration, its constants, or a value to pack is inconsistent."""


def _hint(name: str, candidates: Iterable[str]) -> str:
    from ghvppc._validation import closest  # pydantic: only on the error path

    return closest(name, candidates)


@dataclass(frozen=True)
class Entry:
    """One named entry of a layout: ``size`` consecutive floats.

    Attributes
    ----------
    const : str
        Name of the generated index constant (ALL_CAPS, e.g. ``"S_ALPHA"``).
    name : str
        Name of the entry in :meth:`Layout.pack` / :meth:`Layout.unpack` and, for
        exported layouts, of the result variable (``"alpha"``).
    unit : str
        SI unit (UDUNITS spelling: ``"rad"``, ``"m/s"``, ``"rad/s^2"``, ``"1"``).
    doc : str
        Meaning, one line (the docs tables print it).
    size : int
        Number of floats.
    labels : tuple of str
        Names of the elements when ``size > 1`` (channels); exported series are called
        ``f"{name}_{label}"``.
    long_name : str
        ``long_name`` of exported series (default: ``doc``).
    block : Layout or None
        Layout of one repetition of a nested block (``size`` is a multiple of its size).
    export : bool
        Whether :meth:`Layout.columns` lists the entry.
    tags : frozenset of str
        Free-form flags for consumers (e.g. ``"ppc"``: exported for PPC controllers only).
    """

    const: str
    name: str
    unit: str = "1"
    doc: str = ""
    size: int = 1
    labels: tuple[str, ...] = ()
    long_name: str = ""
    block: Layout | None = None
    export: bool = True
    tags: frozenset[str] = field(default_factory=frozenset)

    def __post_init__(self) -> None:
        if not _CONST.match(self.const):
            raise LayoutError(f"constant name {self.const!r} must be ALL_CAPS")
        if not _IDENT.match(self.name):
            raise LayoutError(f"entry name {self.name!r} must be an identifier")
        if isinstance(self.size, bool) or not isinstance(self.size, int) or self.size < 1:
            raise LayoutError(f"{self.const}: size must be a positive int, got {self.size!r}")
        if self.labels and len(self.labels) != self.size:
            raise LayoutError(
                f"{self.const}: {len(self.labels)} labels for an entry of size {self.size}"
            )
        if self.block is not None and self.size % self.block.size:
            raise LayoutError(
                f"{self.const}: size {self.size} is not a multiple of the block size "
                f"{self.block.size} of {self.block.title!r}"
            )

    @property
    def element_names(self) -> tuple[str, ...]:
        """Names of the entry's floats: ``name`` or ``name_label`` (``name_k`` if unlabelled)."""
        if self.size == 1:
            return (self.name,)
        labels = self.labels or tuple(str(k) for k in range(self.size))
        return tuple(f"{self.name}_{lab}" for lab in labels)


def entry(
    const: str,
    name: str,
    unit: str = "1",
    doc: str = "",
    *,
    size: int = 1,
    labels: Sequence[str] = (),
    long_name: str = "",
    block: Layout | None = None,
    export: bool = True,
    tags: Iterable[str] = (),
) -> Entry:
    """Shorthand for :class:`Entry` (positional ``const, name, unit, doc``)."""
    return Entry(
        const, name, unit, doc, size, tuple(labels), long_name, block, export, frozenset(tags)
    )


class Layout:
    """An ordered, named, unit-carrying layout of a flat float64 array.

    Parameters
    ----------
    title : str
        What the array is (docs, error messages).
    entries : sequence of Entry
        In array order; names and constants must be unique.
    start : int
        Index of the first entry inside the enclosing array (default 0).
    size_const : str, optional
        Name of a generated constant holding the number of floats (``"N_STATE"``).
    doc : str
        One paragraph for the docs table's caption.
    """

    def __init__(
        self,
        title: str,
        entries: Sequence[Entry],
        *,
        start: int = 0,
        size_const: str | None = None,
        doc: str = "",
    ) -> None:
        if not entries:
            raise LayoutError(f"layout {title!r} has no entries")
        if isinstance(start, bool) or not isinstance(start, int) or start < 0:
            raise LayoutError(f"layout {title!r}: start must be an int >= 0, got {start!r}")
        self.title = title
        self.entries: tuple[Entry, ...] = tuple(entries)
        #: the layouts this one was joined from (:meth:`concat`); their modules hold
        #: their constants, so :meth:`constant_lines` leaves them out
        self.parts: tuple[Layout, ...] = ()
        self.start = start
        self.size_const = size_const
        self.doc = doc
        seen_names: set[str] = set()
        seen_consts: set[str] = set() if size_const is None else {size_const}
        if size_const is not None and not _CONST.match(size_const):
            raise LayoutError(f"constant name {size_const!r} must be ALL_CAPS")
        offsets: dict[str, int] = {}
        k = start
        for e in self.entries:
            if e.name in seen_names:
                raise LayoutError(f"layout {title!r}: duplicate entry name {e.name!r}")
            if e.const in seen_consts:
                raise LayoutError(f"layout {title!r}: duplicate constant {e.const!r}")
            seen_names.add(e.name)
            seen_consts.add(e.const)
            offsets[e.name] = k
            k += e.size
        self._offsets = offsets
        self._by_name = {e.name: e for e in self.entries}
        self.stop = k
        #: number of floats
        self.size = k - start

    def __repr__(self) -> str:
        return f"Layout({self.title!r}, {len(self.entries)} entries, [{self.start}, {self.stop}))"

    def __len__(self) -> int:
        return self.size

    @property
    def span(self) -> slice:
        """``slice(start, stop)``: where the layout sits in the enclosing array."""
        return slice(self.start, self.stop)

    @property
    def names(self) -> tuple[str, ...]:
        """Entry names in array order."""
        return tuple(e.name for e in self.entries)

    def entry(self, name: str) -> Entry:
        """The entry called ``name`` (an unknown name is an error with a close-match hint)."""
        try:
            return self._by_name[name]
        except KeyError:
            raise LayoutError(
                f"{self.title}: no entry {name!r}{_hint(name, self._by_name)}"
            ) from None

    def index(self, name: str) -> int:
        """Absolute index of the first float of entry ``name``."""
        self.entry(name)
        return self._offsets[name]

    def slice(self, name: str) -> slice:
        """Absolute slice of entry ``name``."""
        k = self.index(name)
        return slice(k, k + self._by_name[name].size)

    def constants(self) -> dict[str, int]:
        """Generated constants: each entry's ``const`` -> absolute index, then ``size_const``."""
        out = {e.const: self._offsets[e.name] for e in self.entries}
        if self.size_const is not None:
            out[self.size_const] = self.size
        return out

    def constant_lines(self) -> list[str]:
        """The constant block as source lines (``NAME = 12  # name [unit]``).

        A joined layout (:meth:`concat`) writes only its ``size_const``: the parts'
        constants live in the parts' modules (the declaring module imports them, and
        :meth:`verify` checks them there too).
        """
        lines = []
        for e in () if self.parts else self.entries:
            k = self._offsets[e.name]
            what = f"{e.size} x " if e.size > 1 else ""
            unit = "" if e.block is not None else f" [{e.unit}]"
            lines.append(f"{e.const} = {k}  # {what}{e.name}{unit}")
        if self.size_const is not None:
            lines.append(f"{self.size_const} = {self.size}  # floats in {self.title}")
        return lines

    def verify(self, namespace: Mapping[str, Any]) -> None:
        """Raise :class:`LayoutError` unless ``namespace`` holds every constant, exactly.

        Declaring modules call ``LAYOUT.verify(globals())`` after their generated block.
        """
        if REGENERATING:
            return
        bad = [
            f"{c} = {namespace.get(c, '<missing>')!r} (declared {v})"
            for c, v in self.constants().items()
            if type(namespace.get(c)) is not int or namespace[c] != v
        ]
        if bad:
            raise LayoutError(
                f"{self.title}: index constants out of date with the declaration: "
                + "; ".join(bad)
                + " (run python tools/layouts.py)"
            )

    # ------------------------------------------------------------------ values
    def pack(
        self, values: Mapping[str, Any], *, default: float | None = None
    ) -> NDArray[np.float64]:
        """The flat array (length :attr:`size`) from ``{name: value}``.

        Multi-float entries take a sequence of ``size`` numbers.  An unknown name or a
        wrong length is an error; a missing name is an error unless ``default`` is
        given.  Indices are relative to :attr:`start` (``array[0]`` is the first entry).
        """
        import numpy as np

        unknown = [n for n in values if n not in self._by_name]
        if unknown:
            n = unknown[0]
            raise LayoutError(f"{self.title}: unknown entry {n!r}{_hint(n, self._by_name)}")
        out = np.empty(self.size, dtype=np.float64)
        for e in self.entries:
            k = self._offsets[e.name] - self.start
            if e.name not in values:
                if default is None:
                    raise LayoutError(f"{self.title}: no value for {e.name!r}")
                out[k : k + e.size] = default
                continue
            v = values[e.name]
            if e.size == 1 and type(v) is float:
                # the common case, without an array round trip (the same float64)
                out[k] = v
                continue
            v = np.asarray(v, dtype=np.float64).reshape(-1)
            if v.size != e.size:
                raise LayoutError(
                    f"{self.title}: {e.name!r} takes {e.size} number(s), got {v.size}"
                )
            out[k : k + e.size] = v
        return out

    def unpack(self, array: ArrayLike) -> dict[str, Any]:
        """``{name: float}`` (``tuple`` of floats for multi-float entries) from the array."""
        import numpy as np

        a = np.asarray(array, dtype=np.float64)
        if a.shape != (self.size,):
            raise LayoutError(f"{self.title}: expected shape ({self.size},), got {a.shape}")
        out: dict[str, Any] = {}
        for e in self.entries:
            k = self._offsets[e.name] - self.start
            seg = a[k : k + e.size]
            out[e.name] = float(seg[0]) if e.size == 1 else tuple(float(v) for v in seg)
        return out

    # ------------------------------------------------------------------ exports
    def columns(self, *, tags: Iterable[str] | None = None) -> list[tuple[int, str, str, str]]:
        """``(absolute index, variable name, unit, long_name)`` of every exported float.

        Entries with ``export=False`` are left out; with ``tags`` given, so is every
        tagged entry that has none of them.  A multi-float entry gives one column per
        element (``name_label``); its long name gets `` (label)`` appended.
        """
        allowed = None if tags is None else frozenset(tags)
        out = []
        for e in self.entries:
            if not e.export or (e.tags and allowed is not None and not e.tags & allowed):
                continue
            k = self._offsets[e.name]
            long = e.long_name or e.doc
            labels = e.labels or tuple(str(j) for j in range(e.size))
            for j, var in enumerate(e.element_names):
                ln = long if e.size == 1 else f"{long} ({labels[j]})"
                out.append((k + j, var, e.unit, ln))
        return out

    def markdown(self) -> str:
        """The docs table of the layout (index, constant, name, unit, meaning)."""
        head = f"`{self.title}`: {self.size} floats" + (
            f" (`{self.size_const}`)" if self.size_const else ""
        )
        if self.start:
            head += f", from index {self.start} of the enclosing array"
        head += "."
        if self.doc:
            head += f" {self.doc[0].upper()}{self.doc[1:]}."
        rows = [
            head,
            "",
            "| index | constant | name | unit | meaning |",
            "|---|---|---|---|---|",
        ]
        for e in self.entries:
            k = self._offsets[e.name]
            idx = str(k) if e.size == 1 else f"{k}–{k + e.size - 1}"
            meaning = e.doc
            if e.labels:
                meaning += f" ({', '.join(e.labels)})"
            if e.block is not None:
                reps = e.size // e.block.size
                meaning += f"; {reps} x `{e.block.title}` ({e.block.size} each)"
            if not e.export:
                meaning += "; not exported"
            elif e.tags:
                meaning += f"; exported for `{'`, `'.join(sorted(e.tags))}` only"
            unit = "–" if e.block is not None else f"`{e.unit}`"
            rows.append(f"| {idx} | `{e.const}` | `{e.name}` | {unit} | {meaning} |")
        return "\n".join(rows) + "\n"

    @classmethod
    def concat(
        cls,
        title: str,
        parts: Sequence[Layout],
        *,
        size_const: str | None = None,
        doc: str = "",
    ) -> Layout:
        """One layout from parts that abut (each part's ``start`` is the previous ``stop``)."""
        k = parts[0].start
        for p in parts:
            if p.start != k:
                raise LayoutError(f"{title}: part {p.title!r} starts at {p.start}, expected {k}")
            k = p.stop
        out = cls(
            title,
            [e for p in parts for e in p.entries],
            start=parts[0].start,
            size_const=size_const,
            doc=doc,
        )
        out.parts = tuple(parts)
        return out

"""Count literal integer indexing and sizing of packed arrays in ``src/`` (issue #8 item 1).

Run ``python tools/literal_index.py`` (summary) or ``-v`` (every site, ``file:line``).
The count is syntactic (``ast``), so it is reproducible and independent of formatting.
``aero/_kernel_generated.py`` (generated, reviewed through its generator) is skipped.

What counts
-----------
A **packed array** is an expression whose last identifier is one of :data:`PACKED`
(``x``, ``self.x``, ``result.x``, ``np.asarray(result.x, ...)`` all resolve to ``x``).
These are the names the code gives the state vector, the plant-parameter block, the
controller parameters and state, the diagnostics row, the health-limit vector, the
disturbance table and the aero-piece scratch.  Its **layout axis** is the last element
of a subscript (``x[k]``, ``X[:, k]``: recorded series are ``(time, layout)``).

Three kinds of site are counted:

``index``
    the layout-axis index is an integer literal, or a slice with a literal bound:
    ``x[6]``, ``x0[12:15]``, ``result.x[:, 6:9]``, ``cp[3:]``.  Negative literals
    (``x[-1]``) and 0 as a slice *start* of an open slice (``a[0:]``) are not
    positions in a layout and are not counted; ``x[0]`` is.
``offset``
    the layout-axis index (or a slice bound) is a sum whose top-level operands include
    a positive integer literal: ``12 + k``, ``6 + ch``, ``S_ALPHA + 1``, ``G_E + 2``,
    ``QS_GS + 9``, ``base + 5``.  Reported in two groups: offset from a *named constant*
    (an ALL_CAPS name: the element of a multi-entry field, or a literal field size) and
    offset from a *variable* (``12 + k``: a literal position).
``size``
    an integer literal ``n >= 4`` anywhere in the size argument of
    ``np.empty/zeros/ones/full`` (``np.empty(28)``, ``np.zeros((L.N_PLANT, 15))``), or
    ``range(n)`` / ``range(a, n)`` with a literal ``4 <= n < 100``.  ``3`` is the
    channel count of the attitude problem (alpha, beta, mu / q, r, p / the three
    surfaces), a dimension of the problem and not a packed layout, so it stays literal
    everywhere; ``range(100)`` and larger are iteration caps, not sizes.

A line that carries the comment ``# literal-index: not a layout`` is skipped (for the
few names in :data:`PACKED` that also name something else, e.g. a ``(t, values)``
pair called ``x`` in a plot); ``-v`` lists such lines too, so they stay reviewable.

Not counted: subscripts of arrays not named in :data:`PACKED` (3x3 matrices, the PPC
step's output tuples, strings, lists), and literal indices *inside* a layout's own
declaration module (none: declarations hold no subscripts).
"""

from __future__ import annotations

import argparse
import ast
import re
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "ghvppc"
SKIP = {"_kernel_generated.py"}

#: last identifier of a packed array (see the module docstring)
PACKED = frozenset(
    {
        # state vector and recorded state series
        "x", "x0", "xs", "x0s", "X", "xdot", "dxdt", "out_x", "state",
        # packed plant parameters (true and nominal)
        "P", "MP",
        # controller parameters and state
        "CP", "cp", "CS", "cs",
        # diagnostics row and recorded diagnostics
        "diag", "out_diag",
        # health-limit vector
        "H",
        # disturbance table (rows are events, the layout axis is the column)
        "D",
        # aero pieces / affine-model scratch
        "pc", "pieces", "scratch",
    }
)  # fmt: skip
_CONST = re.compile(r"^_?[A-Z][A-Z0-9_]*$")
OPT_OUT = "# literal-index: not a layout"
_SIZERS = frozenset({"empty", "zeros", "ones", "full"})


@dataclass(frozen=True)
class Site:
    """One counted site."""

    path: str
    line: int
    kind: str  # "index", "offset-const", "offset-var", "size", "opted-out"
    text: str


def _last_name(node: ast.expr) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        return node.attr
    if isinstance(node, ast.Call) and node.args:  # np.asarray(result.x, ...)
        fn = node.func
        fname = fn.attr if isinstance(fn, ast.Attribute) else getattr(fn, "id", "")
        if fname in ("asarray", "array", "ascontiguousarray"):
            return _last_name(node.args[0])
    if isinstance(node, ast.Subscript):  # x[i][j]: not a layout access
        return None
    return None


def _int_literal(node: ast.expr | None) -> int | None:
    if isinstance(node, ast.Constant) and type(node.value) is int:
        return node.value
    return None


def _terms(node: ast.expr) -> list[ast.expr]:
    """Top-level operands of a chain of ``+`` / ``-``."""
    if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub)):
        return [*_terms(node.left), *_terms(node.right)]
    return [node]


def _classify_scalar(node: ast.expr, *, slice_start: bool = False) -> str | None:
    """Kind of a layout-axis index expression (or slice bound), or None."""
    v = _int_literal(node)
    if v is not None:
        if v < 0 or (slice_start and v == 0):
            return None
        return "index"
    if isinstance(node, ast.UnaryOp):  # -1
        return None
    if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub)):
        terms = _terms(node)
        lits = [t for t in terms if (_int_literal(t) or 0) > 0]
        if not lits:
            return None
        others = [t for t in terms if t not in lits]
        named = any(
            (isinstance(t, ast.Name) and _CONST.match(t.id))
            or (isinstance(t, ast.Attribute) and _CONST.match(t.attr))
            for t in others
        )
        return "offset-const" if named else "offset-var"
    return None


def _classify_subscript(node: ast.Subscript) -> str | None:
    if _last_name(node.value) not in PACKED:
        return None
    idx = node.slice
    if isinstance(idx, ast.Tuple):
        if not idx.elts:
            return None
        idx = idx.elts[-1]
    if isinstance(idx, ast.Slice):
        kinds = [
            _classify_scalar(b, slice_start=(b is idx.lower))
            for b in (idx.lower, idx.upper)
            if b is not None
        ]
        kinds = [k for k in kinds if k is not None]
        return kinds[0] if kinds else None
    if isinstance(idx, (ast.List, ast.Tuple)):  # fancy index x0[[0, 1, 3]]
        return "index" if any(_int_literal(e) is not None for e in idx.elts) else None
    return _classify_scalar(idx)


def _classify_call(node: ast.Call) -> str | None:
    fn = node.func
    name = fn.attr if isinstance(fn, ast.Attribute) else getattr(fn, "id", None)
    if not node.args:
        return None
    if name in _SIZERS and isinstance(fn, ast.Attribute):
        lits = [_int_literal(n) for n in ast.walk(node.args[0]) if isinstance(n, ast.expr)]
        return "size" if any(v is not None and v >= 4 for v in lits) else None
    if name == "range" and isinstance(fn, ast.Name):
        stop = node.args[1] if len(node.args) >= 2 else node.args[0]
        v = _int_literal(stop)
        return "size" if v is not None and 4 <= v < 100 else None
    return None


def scan_file(path: Path, root: Path = ROOT) -> list[Site]:
    """Every counted site in one file."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    rel = str(path.relative_to(root)) if path.is_relative_to(root) else str(path)
    lines = path.read_text(encoding="utf-8").splitlines()
    out = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.expr):
            continue
        kind = None
        if isinstance(node, ast.Subscript):
            kind = _classify_subscript(node)
        elif isinstance(node, ast.Call):
            kind = _classify_call(node)
        if kind is not None and OPT_OUT in lines[node.lineno - 1]:
            kind = "opted-out"
        if kind is not None:
            out.append(Site(rel, node.lineno, kind, ast.unparse(node)))
    return sorted(out, key=lambda s: (s.path, s.line, s.text))


def scan(src: Path = SRC) -> list[Site]:
    """Every counted site under ``src``."""
    sites: list[Site] = []
    for f in sorted(src.rglob("*.py")):
        if f.name not in SKIP:
            sites.extend(scan_file(f))
    return sites


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-v", "--verbose", action="store_true", help="list every site")
    ap.add_argument("src", nargs="?", type=Path, default=SRC)
    args = ap.parse_args(argv)
    sites = scan(args.src)
    if args.verbose:
        for s in sites:
            print(f"{s.path}:{s.line}: [{s.kind}] {s.text}")
    opted = [s for s in sites if s.kind == "opted-out"]
    sites = [s for s in sites if s.kind != "opted-out"]
    kinds = Counter(s.kind for s in sites)
    files = Counter(s.path for s in sites)
    print(
        f"literal sites: {len(sites)} in {len(files)} files "
        f"(index {kinds['index']}, offset from a variable {kinds['offset-var']}, "
        f"offset from a constant {kinds['offset-const']}, size {kinds['size']})"
    )
    skips = sum(
        f.read_text(encoding="utf-8").count("# fmt: skip")
        for f in sorted(args.src.rglob("*.py"))
        if f.name not in SKIP
    )
    print(f"opted out ('{OPT_OUT}'): {len(opted)}")
    print(f"'# fmt: skip' markers: {skips}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Write the index-constant blocks and the docs tables of every declared packed layout.

Each layout is declared once (a :class:`ghvppc._layout.Layout` in its module).  This
tool rewrites, from those declarations,

* in ``src/ghvppc/**.py``: the lines between ``# <layout NAME>`` and ``# </layout>``
  with the module's ``NAME.constant_lines()`` (plain ``CONST = 12`` lines the kernels
  index with; the module's ``NAME.verify(globals())`` checks them at import);
* in ``docs/**.md``: the lines between ``<!-- layout package.module:NAME -->`` and
  ``<!-- /layout -->`` with ``NAME.markdown()``.

    python tools/layouts.py           # rewrite what is stale, list the files
    python tools/layouts.py --check   # exit 1 (and list them) if anything is stale

``tests/unit/test_layouts.py`` runs the check.
"""

from __future__ import annotations

import argparse
import importlib
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
DOCS = ROOT / "docs"

_SRC_OPEN = re.compile(r"^# <layout (?P<name>[A-Z_][A-Z0-9_]*)>")
_SRC_CLOSE = "# </layout>"
_DOC_OPEN = re.compile(r"^<!-- layout (?P<module>[\w.]+):(?P<name>[A-Z_][A-Z0-9_]*) -->\s*$")
_DOC_CLOSE = "<!-- /layout -->"


def _check_layout(obj, where: str):  # type: ignore[no-untyped-def]
    import ghvppc._layout as L

    if not isinstance(obj, L.Layout):
        raise SystemExit(f"{where} is not a ghvppc._layout.Layout")
    return obj


def _layout(module: str, name: str):  # type: ignore[no-untyped-def]
    """The layout ``module.NAME`` of an imported module (docs tables)."""
    import ghvppc._layout as L

    L.REGENERATING = True  # import a module even if a block is stale (to rewrite it)
    try:
        obj = getattr(importlib.import_module(module), name)
    finally:
        L.REGENERATING = False
    return _check_layout(obj, f"{module}.{name}")


def _declared(path: Path, text: str, name: str):  # type: ignore[no-untyped-def]
    """The layout ``NAME`` declared in ``path``, from the source *above* its block.

    A declaration precedes its block, and the code after the block may use the
    constants: running only the prefix works even while the block is empty or stale.
    """
    import ghvppc._layout as L

    lines = text.splitlines(keepends=True)
    cut = next(i for i, ln in enumerate(lines) if ln.startswith(f"# <layout {name}>"))
    ns = {"__name__": _module_of(path) + ".__layout_prefix__", "__file__": str(path)}
    L.REGENERATING = True
    try:
        exec(compile("".join(lines[:cut]), str(path), "exec"), ns)  # noqa: S102 - our source
    finally:
        L.REGENERATING = False
    return _check_layout(ns.get(name), f"{path.name}:{name}")


def _module_of(path: Path) -> str:
    rel = path.relative_to(SRC).with_suffix("")
    return ".".join(rel.parts)


_TOLERANT = False
#: blocks a tolerant pass could not evaluate yet
DEFERRED: list[str] = []


def _rewrite(text: str, open_re: re.Pattern[str], close: str, render) -> str:  # type: ignore[no-untyped-def]
    lines = text.splitlines(keepends=True)
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        m = open_re.match(line)
        out.append(line)
        i += 1
        if not m:
            continue
        j = i
        while j < len(lines) and lines[j].strip() != close:
            j += 1
        if j == len(lines):
            raise SystemExit(f"unclosed layout block {line.strip()!r}")
        try:
            out.extend(s + "\n" for s in render(m))
        except Exception as exc:  # noqa: BLE001 - only in tolerant passes (see stale())
            if not _TOLERANT:
                raise
            DEFERRED.append(f"{line.strip()} ({type(exc).__name__}: {exc})")
            out.extend(lines[i:j])  # keep the old block; the next pass retries
        i = j  # the closing line is appended next round
    return "".join(out)


def render_source(path: Path) -> str:
    """The file's text with every constant block regenerated."""
    text = path.read_text(encoding="utf-8")
    return _rewrite(
        text, _SRC_OPEN, _SRC_CLOSE, lambda m: _declared(path, text, m["name"]).constant_lines()
    )


def render_doc(path: Path) -> str:
    """The docs page's text with every layout table regenerated."""
    text = path.read_text(encoding="utf-8")
    return _rewrite(
        text,
        _DOC_OPEN,
        _DOC_CLOSE,
        lambda m: _layout(m["module"], m["name"]).markdown().splitlines(),
    )


def targets() -> list[Path]:
    """Files that hold at least one layout block."""
    out = []
    for p in sorted((SRC / "ghvppc").rglob("*.py")):
        t = p.read_text(encoding="utf-8")
        if "# <layout " in t:
            out.append(p)
    for p in sorted(DOCS.rglob("*.md")):
        if "<!-- layout " in p.read_text(encoding="utf-8"):
            out.append(p)
    return out


def stale(*, tolerant: bool = False) -> dict[Path, str]:
    """``{path: regenerated text}`` of every file whose blocks are out of date.

    With ``tolerant``, a file whose layouts cannot be evaluated yet (it imports a module
    whose own block is still stale) is skipped: the next pass gets it.
    """
    global _TOLERANT
    out = {}
    _TOLERANT = tolerant
    try:
        for p in targets():
            new = render_doc(p) if p.suffix == ".md" else render_source(p)
            if new != p.read_text(encoding="utf-8"):
                out[p] = new
    finally:
        _TOLERANT = False
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only report stale files")
    ap.add_argument("--one-pass", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.check:
        todo = stale()
        for p in todo:
            print("stale: " + str(p.relative_to(ROOT)))
        if not todo:
            print(f"{len(targets())} files current")
        return 1 if todo else 0
    if args.one_pass:
        todo = stale(tolerant=True)
        for p, new in todo.items():
            print("wrote: " + str(p.relative_to(ROOT)))
            p.write_text(new, encoding="utf-8")
        if todo:
            return 3
        for d in DEFERRED:
            print(f"cannot evaluate: {d}", file=sys.stderr)
        return 1 if DEFERRED else 0
    # a block may feed another module's layout (a size): rewrite until nothing changes,
    # each pass in a fresh interpreter so that it imports the files the last one wrote
    for _ in range(8):
        rc = subprocess.call([sys.executable, __file__, "--one-pass"])
        if rc == 0:
            print(f"{len(targets())} files current")
            return 0
        if rc != 3:
            return rc
    print("layout blocks did not settle in 8 passes", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())

"""Layer properties that the import contract (``lint-imports``) cannot see.

The import direction itself is enforced by ``[tool.importlinter]`` in pyproject.toml
(run by .ci/run).  Here: validating scenarios compiles no kernel, and the integrator
package stays importable without any plant package (checked in a fresh interpreter,
so earlier tests' imports and compilations cannot hide a violation).
"""

from __future__ import annotations

import json
import subprocess
import sys

_COMPILED = """
import json, sys
from numba.core.registry import CPUDispatcher
def compiled():
    out = []
    for name, mod in list(sys.modules.items()):
        if not name.startswith("ghvppc"):
            continue
        for attr, v in list(vars(mod).items()):
            if isinstance(v, CPUDispatcher) and v.signatures:
                out.append(f"{name}.{attr}")
    return sorted(set(out))
"""


def _run(code: str) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", _COMPILED + code], capture_output=True, text=True, check=True
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def test_validating_every_packaged_scenario_compiles_nothing():
    res = _run(
        "from ghvppc.scenarios.registry import load_all\n"
        "n = len(load_all())\n"
        "print(json.dumps({'n': n, 'compiled': compiled()}))\n"
    )
    assert res["n"] >= 7
    assert res["compiled"] == []


def test_integrate_imports_no_plant_package():
    res = _run(
        "import ghvppc.integrate, ghvppc.integrate.rk\n"
        "plant = ('aero', 'atmosphere', 'vehicle', 'actuators')\n"
        "mods = [m for m in sys.modules if m.startswith('ghvppc.') and m.split('.')[1] in plant]\n"
        "print(json.dumps({'plant': mods, 'compiled': compiled()}))\n"
    )
    assert res["plant"] == []
    assert res["compiled"] == []


def test_library_never_switches_the_matplotlib_backend():
    """No module calls ``matplotlib.use`` or imports pyplot (figures are plain ``Figure``s)."""
    import ast
    from pathlib import Path

    import ghvppc

    bad = []
    for path in sorted(Path(ghvppc.__file__).parent.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
                if node.func.attr == "use" and getattr(node.func.value, "id", "") in (
                    "matplotlib",
                    "mpl",
                ):
                    bad.append(f"{path.name}:{node.lineno} matplotlib.use")
            elif isinstance(node, ast.Import | ast.ImportFrom):
                names = [a.name for a in node.names]
                mod = getattr(node, "module", None) or ""
                if (
                    "matplotlib.pyplot" in names
                    or mod == "matplotlib.pyplot"
                    or (mod == "matplotlib" and "pyplot" in names)
                ):
                    bad.append(f"{path.name}:{node.lineno} imports pyplot")
    assert bad == []

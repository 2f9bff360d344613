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


def test_import_ghvppc_changes_nothing_in_the_process(tmp_path):
    """No environment variable set, numba not imported, no folder created or deleted."""
    import os

    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "GHVPPC_CACHE_DIR")}
    env["XDG_CACHE_HOME"] = str(tmp_path)
    (tmp_path / "ghvppc" / "numba-old").mkdir(parents=True)
    os.utime(tmp_path / "ghvppc" / "numba-old", (0, 0))  # idle for decades
    code = (
        "import json, os, sys\n"
        "before = dict(os.environ)\n"
        "import ghvppc\n"
        "print(json.dumps({'env_same': dict(os.environ) == before,\n"
        "                  'numba': 'numba' in sys.modules}))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env
    ).stdout
    res = json.loads(out.strip().splitlines()[-1])
    assert res == {"env_same": True, "numba": False}
    assert [p.name for p in (tmp_path / "ghvppc").iterdir()] == ["numba-old"]


def test_kernel_cache_is_scoped_to_the_package(tmp_path):
    """ghvppc's kernels cache under GHVPPC_CACHE_DIR; a user's own function where numba puts it."""
    import os

    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["GHVPPC_CACHE_DIR"] = str(tmp_path / "ghv")
    user = tmp_path / "user"
    user.mkdir()
    (user / "mine.py").write_text(
        "from numba import njit\n\n@njit(cache=True)\ndef twice(x):\n    return 2.0 * x\n"
    )
    env["PYTHONPATH"] = str(user) + os.pathsep + env.get("PYTHONPATH", "")
    code = (
        "import json, os, numba\n"
        "from ghvppc.actuators.servo import clip\n"
        "import mine\n"
        "clip(3.0, 0.0, 1.0); mine.twice(1.0)\n"
        "print(json.dumps({'numba_dir': numba.config.CACHE_DIR,\n"
        "                  'env': 'NUMBA_CACHE_DIR' in os.environ}))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env
    ).stdout
    res = json.loads(out.strip().splitlines()[-1])
    assert res == {"numba_dir": "", "env": False}
    ours = sorted(p.name for p in (tmp_path / "ghv").glob("numba-*/actuators/*.nbi"))
    assert ours and all(n.startswith("servo.") for n in ours)
    assert not list((tmp_path / "ghv").rglob("mine.*"))
    assert list((user / "__pycache__").glob("mine.twice-*.nbi"))


def test_every_kernel_module_places_its_cache_through_ghvppc_jit():
    """A module that compiles kernels takes ``njit`` from ``ghvppc._jit`` (else its cached
    kernels would go next to the source and could run stale inlined callees, and would
    load from the disk cache through numba's registry refresh: ``_jit.cached_loads``)."""
    import ast
    from pathlib import Path

    import ghvppc

    bad = []
    for path in sorted(Path(ghvppc.__file__).parent.rglob("*.py")):
        if path.name in ("_jit.py", "_jitcache.py"):
            continue
        tree = ast.parse(path.read_text(), str(path))
        imports_jit = False
        decorates = False
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module == "ghvppc._jit":
                imports_jit = True
            elif isinstance(node, ast.Import) and any(a.name == "ghvppc._jit" for a in node.names):
                imports_jit = True
            elif isinstance(node, ast.ImportFrom) and node.module == "numba":
                if any(a.name in ("njit", "jit", "vectorize", "prange") for a in node.names):
                    bad.append(f"{path.name}: from numba import {node.names[0].name}")
            elif isinstance(node, ast.Attribute) and node.attr in ("njit", "jit"):
                if getattr(node.value, "id", "") == "numba":
                    decorates = True
                    bad.append(f"{path.name}:{node.lineno}: numba.{node.attr}, not ghvppc._jit's")
        if decorates and not imports_jit:
            bad.append(f"{path.name}: numba.njit without ghvppc._jit")
    assert bad == []

"""Third-party controllers: specs, entry points, instances; compiled and Python.

The compiled-loop tests compile one specialised loop each (~10 s, once per process):
the shipped example copied outside the repository, and a wrapper of the built-in PID
kernels (the specialised loop must reproduce ``-c pid`` bit for bit: same loop code,
only the controller calls rebound).  Built-ins load through the same path
(``load_controller``), and the prange executor runs a compiled plugin in its own
parallel kernel next to a built-in's.
"""

from __future__ import annotations

import json
import pickle
import shutil
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import ghvppc
from ghvppc.cli.main import main
from ghvppc.control.protocol import FixedGainController
from ghvppc.control.registry import from_object, load_controller
from ghvppc.scenarios.controllers import ControllerError, build_controller
from ghvppc.scenarios.loader import ScenarioError, load_scenario
from ghvppc.simulate.api import build_run_spec

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "controllers" / "attitude_pd.py"

PID_WRAPPER = '''
from numba import njit
from ghvppc.control.pid import N_PID_STATE, pid_reset, pid_step
from ghvppc.simulate.api import build_run_spec


@njit
def _reset(t, x, cmd, dt, CP, CS, MP):
    pid_reset(t, x, cmd, CP, CS, MP)


@njit
def _step(t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag):
    pid_step(t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag)


class WrappedPID:
    """The built-in PID's kernels as a plugin (same CP as -c pid)."""

    name = "wrapped-pid"
    state_size = N_PID_STATE
    reset = staticmethod(_reset)
    step = staticmethod(_step)

    def __init__(self, scenario="faithful-pitch-step"):
        self.CP = build_run_spec(scenario, "pid").controller_params

    def pack(self):
        return self.CP
'''


@pytest.fixture(scope="module")
def copied_example(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The shipped example copied outside the repository."""
    path = tmp_path_factory.mktemp("elsewhere") / "attitude_pd.py"
    shutil.copy(EXAMPLE, path)
    return path


def test_example_copied_outside_completes_and_tracks(copied_example: Path) -> None:
    plugin = load_controller(f"{copied_example}:AttitudePD")
    assert plugin.compiled and plugin.name == "attitude-pd"
    res = ghvppc.simulate("faithful-pitch-step", controller=type(plugin.obj)())
    assert res.termination == "completed"
    assert res.tracked, res.metrics().get("tracked_reason")
    assert res.attrs["controller"] == "attitude-pd"
    params = json.loads(res.attrs["parameters"])["controller"]
    assert params["kp_alpha"] == 40.0
    # by spec string: the same module (loaded once), the same numbers
    again = ghvppc.simulate("faithful-pitch-step", controller=f"{copied_example}:AttitudePD")
    np.testing.assert_array_equal(again.x, res.x)
    assert json.loads(again.attrs["parameters"])["controller"]["spec"].endswith(":AttitudePD")


def test_example_via_cli_spec(
    copied_example: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    spec = f"{copied_example}:AttitudePD"
    code = main(["run", "faithful-pitch-step", "-c", spec, "-o", str(out), "-j", "1",
                 "--no-figures", "--set", "duration=4"])  # fmt: skip
    cap = capsys.readouterr()
    assert code == 0, cap.err
    run_dir = out / "faithful-pitch-step" / "attitude-pd"
    assert (run_dir / "timeseries.nc").is_file()
    assert "attitude-pd" in (out / "faithful-pitch-step" / "metrics.csv").read_text()


def test_specialised_loop_reproduces_builtin_bit_for_bit(tmp_path: Path) -> None:
    path = tmp_path / "wrapped_pid.py"
    path.write_text(PID_WRAPPER)
    plugin = load_controller(f"{path}:WrappedPID")
    assert plugin.compiled
    ref = ghvppc.simulate("faithful-pitch-step", "pid", duration=4)
    got = ghvppc.simulate("faithful-pitch-step", controller=plugin.obj, duration=4)
    for name in ("t", "x", "u", "diag", "cmd", "flags"):
        np.testing.assert_array_equal(getattr(got, name), getattr(ref, name), err_msg=name)


def test_python_controller_through_the_same_entry_point() -> None:
    # a Python re-implementation of the fixed-gain kernel: bit-identical to built-in lqr
    spec = build_run_spec("faithful-pitch-step", "lqr", overrides={"duration": 1.0})
    gain = np.array(json.loads(spec.attrs["parameters"])["controller"]["gain"])
    py = FixedGainController(spec.x0[12:15], gain)
    assert not from_object(py).compiled
    ref = ghvppc.simulate("faithful-pitch-step", "lqr", duration=1.0)
    got = ghvppc.simulate("faithful-pitch-step", controller=py, duration=1.0)
    np.testing.assert_array_equal(got.x, ref.x)
    np.testing.assert_array_equal(got.u, ref.u)
    assert got.attrs["controller"] == "fixedgaincontroller"


def test_plugin_pickles_by_its_spec(copied_example: Path) -> None:
    plugin = load_controller(f"{copied_example}:AttitudePD")
    back = pickle.loads(pickle.dumps(plugin))
    assert back.ref == plugin.ref and type(back.obj) is type(plugin.obj)


def _write_dist(root: Path, module: str, body: str, entry: str) -> None:
    (root / f"{module}.py").write_text(body)
    info = root / "ghvppc_demo_plugin-1.0.dist-info"
    info.mkdir()
    meta = "Metadata-Version: 2.1\nName: ghvppc-demo-plugin\nVersion: 1.0\n"
    (info / "METADATA").write_text(meta)
    (info / "entry_points.txt").write_text(f"[ghvppc.controllers]\n{entry}\n")


def test_entry_point_group(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _write_dist(tmp_path, "demo_apd", EXAMPLE.read_text(), "apd = demo_apd:AttitudePD")
    monkeypatch.syspath_prepend(str(tmp_path))
    plugin = load_controller("apd")
    assert plugin.name == "attitude-pd" and plugin.compiled
    sc = load_scenario("faithful-pitch-step", {"controllers": ["apd", "nppc"]})
    assert sc.controllers[0] == "apd"
    assert "apd" in ghvppc.scenarios.controllers.available_controllers()
    spec = build_run_spec(sc, "apd")  # builds (compiles nothing)
    assert spec.controller.ref == "apd" and spec.attrs["controller"] == "attitude-pd"


NOT_A_CONTROLLER = "class Thing:\n    pass\n\nVALUE = 3\n"
HALF_COMPILED = textwrap.dedent(
    """
    from numba import njit

    class Half:
        step = staticmethod(njit(lambda t, x, cmd, cmd_dot, dt, CP, CS, MP, u, d: None))

        def reset(self, t, x, cmd):
            pass
    """
)
RAISES = "raise RuntimeError('boom')\n"


@pytest.mark.parametrize(
    ("body", "attr", "fragment"),
    [
        (None, "X", "not found"),
        (NOT_A_CONTROLLER, "Nope", "has no attribute 'Nope'"),
        (NOT_A_CONTROLLER, "Thing", "is not a controller"),
        (NOT_A_CONTROLLER, "VALUE", "is not a controller"),
        (HALF_COMPILED, "Half", "both be compiled or neither"),
        (RAISES, "X", "failed to load: RuntimeError: boom"),
    ],
)
def test_bad_specs_exit_2_with_one_line(
    body: str | None, attr: str, fragment: str, tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    path = tmp_path / "ctl.py"
    if body is not None:
        path.write_text(body)
    out = tmp_path / "out"
    code = main(["run", "faithful-pitch-step", "-c", f"{path}:{attr}", "-o", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and fragment in err, err
    assert not out.exists()


def test_bad_module_spec_and_bad_object() -> None:
    with pytest.raises(ControllerError, match="cannot be imported"):
        load_controller("no_such_module_xyz:Thing")
    with pytest.raises(ScenarioError, match="cannot be imported"):
        load_scenario("faithful-pitch-step", {"controllers": ["no_such_module_xyz:Thing"]})
    sc = load_scenario("faithful-pitch-step")
    with pytest.raises(ControllerError, match="not a controller"):
        build_controller(object(), sc.plant.nominal(), np.zeros(18))


class _BadName:
    name = "has/slash"

    def reset(self, t: float, x: Any, cmd: Any) -> None: ...

    def step(self, t: float, x: Any, cmd: Any, cmd_dot: Any) -> Any: ...


def test_display_name_must_name_a_folder() -> None:
    with pytest.raises(ControllerError, match="names result folders"):
        from_object(_BadName())


PYTHON_PD = textwrap.dedent(
    """
    import numpy as np

    class PyPD:
        name = "py-pd"

        def reset(self, t, x, cmd):
            pass

        def step(self, t, x, cmd, cmd_dot):
            return x[12:15] - 2.0 * (x[6:9] - cmd), None
    """
)


def test_prange_campaign_refuses_a_python_controller_up_front(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "py_pd.py"
    path.write_text(PYTHON_PD)
    out = tmp_path / "camp"
    spec = f"{path}:PyPD"
    code = main(["campaign", "faithful-pitch-step", "-n", "2", "-c", spec, "--seed", "1",
                 "--executor", "prange", "-o", str(out)])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "executor processes" in err, err
    assert not out.exists()


WRONG_SIGNATURE = textwrap.dedent(
    """
    import numpy as np
    from numba import njit

    @njit
    def _reset(t, x, cmd):  # the Python protocol's signature: wrong for a compiled one
        pass

    @njit
    def _step(t, x, cmd, cmd_dot, dt, CP, CS, MP, u_out, diag):
        u_out[0] = 0.0

    class Wrong:
        state_size = 1
        reset = staticmethod(_reset)
        step = staticmethod(_step)

        def pack(self):
            return np.zeros(1)
    """
)


def test_kernel_that_does_not_compile_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "wrong.py"
    path.write_text(WRONG_SIGNATURE)
    with pytest.raises(ControllerError, match="do not compile in the loop") as info:
        ghvppc.simulate("faithful-pitch-step", controller=f"{path}:Wrong", duration=1.0)
    assert "\n" not in str(info.value)


def test_scenario_controller_params_reach_a_plugin_class(copied_example: Path) -> None:
    spec = f"{copied_example}:AttitudePD"
    sc = load_scenario(
        "faithful-pitch-step",
        {"controllers": [spec], "controller_params": {spec: {"kp_alpha": 50.0}}},
    )
    run = build_run_spec(sc, spec)
    assert run.controller.obj.gains["kp_alpha"] == 50.0
    assert json.loads(run.attrs["parameters"])["controller"]["kp_alpha"] == 50.0
    back = pickle.loads(pickle.dumps(run.controller))  # a worker rebuilds it with the options
    assert back.obj.gains["kp_alpha"] == 50.0
    with pytest.raises(ScenarioError, match="kp_alhpa") as info:
        load_scenario("faithful-pitch-step", {"controller_params": {spec: {"kp_alhpa": 1.0}}})
    assert "\n" not in str(info.value)
    with pytest.raises(ScenarioError, match="must be finite and >= 0"):
        load_scenario("faithful-pitch-step", {"controller_params": {spec: {"kp_alpha": -1.0}}})


def test_prange_runs_a_compiled_plugin_next_to_a_builtin(copied_example: Path) -> None:
    from ghvppc.campaign.prange import run_specs_parallel
    from ghvppc.simulate.engine import run

    over = {"duration": 1.0}
    specs = [
        build_run_spec("faithful-pitch-step", "pid", overrides=over),
        build_run_spec("faithful-pitch-step", f"{copied_example}:AttitudePD", overrides=over),
        build_run_spec("faithful-pitch-step", "pid", overrides={"duration": 0.5}),
    ]
    got = run_specs_parallel(specs)
    for spec, res in zip(specs, got, strict=True):
        ref = run(spec)
        assert res.attrs["controller"] == spec.attrs["controller"]
        for name in ("t", "x", "u", "diag"):
            np.testing.assert_array_equal(getattr(res, name), getattr(ref, name), err_msg=name)


def test_builtins_load_like_plugins() -> None:
    from ghvppc.control.registry import BUILTIN, load_object

    for name, ref in BUILTIN.items():
        by_name = load_controller(name)
        by_spec = load_controller(ref)  # the -c package.module:Name form
        assert by_name.compiled and by_name.name == name == by_spec.name
        assert load_object(name) is load_object(ref)
        np.testing.assert_array_equal(by_name.params(), by_spec.params())
        back = pickle.loads(pickle.dumps(by_name))
        assert back.ref == name and type(back.obj) is type(by_name.obj)


def test_builtin_loops_are_disk_cached_and_plugin_loops_are_not(copied_example: Path) -> None:
    """One loop (and one prange kernel) per controller; only the package's own cached."""
    from numba.core.caching import NullCache

    from ghvppc.campaign.prange import parallel_loop
    from ghvppc.control.registry import get_controller, names
    from ghvppc.simulate.loop import controller_loop

    loops = {n: controller_loop(get_controller(n)) for n in names()}  # built, not compiled
    assert len({loop.py_func.__qualname__ for loop in loops.values()}) == len(loops)
    for n, loop in loops.items():
        assert controller_loop(get_controller(n)()) is loop  # class or instance: one loop
        assert not isinstance(loop._cache, NullCache), n
        assert not isinstance(parallel_loop(get_controller(n))._cache, NullCache), n
    plugin = load_controller(f"{copied_example}:AttitudePD")
    assert isinstance(controller_loop(plugin.obj)._cache, NullCache)
    assert isinstance(parallel_loop(plugin.obj)._cache, NullCache)

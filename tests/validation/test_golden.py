"""Golden set: the current code reproduces every recorded run bit for bit.

The record (``tests/validation/golden/golden.json``, written by ``tools/golden.py``)
holds, for each packaged scenario x each of its controllers (every shock amplitude of a
sweep, and the nominal-plant run of a reentry scenario): termination, sample count,
final state and every metric, floats as ``float.hex``.  The comparison is exact (no
tolerance) on a machine like the recording one (``machine`` in the file): the simulation
is deterministic (fixed-step RK4, seeded draws, no threads in the loop), so any
difference is a change of results.  On another CPU the compiled aero kernels round a
few operations differently (FMA contraction for the host), so there the records must
agree within the cross-machine bound of ``tools/golden.py`` (terminations and sample
counts still exact).  If the change is intended, run
``python tools/golden.py`` and commit the new file with the reason in the same commit.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from typing import Any

import pytest

_TOOL = Path(__file__).resolve().parents[2] / "tools" / "golden.py"


def _tool() -> Any:
    spec = importlib.util.spec_from_file_location("ghvppc_golden_tool", _TOOL)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


golden = _tool()
DOC: dict[str, Any] = golden.load()
RECORDED: dict[str, Any] = DOC["runs"]
#: bit for bit on a machine like the recording one; within the cross-machine round-off
#: bound on another (tools/golden.py: CROSS_REL and why)
SAME_MACHINE = golden.same_machine(DOC)


@pytest.fixture(scope="module")
def current() -> dict[str, Any]:
    """Every golden record of the current code (all runs once per test session)."""
    return {golden.key_of(r): r for r in golden.iter_records()}


def test_the_golden_set_covers_every_planned_run(current):
    assert sorted(current) == sorted(RECORDED), "run `python tools/golden.py` and commit"


def test_every_packaged_scenario_and_controller_is_recorded():
    from ghvppc.scenarios.registry import load_all

    have = {(r["scenario"], r["controller"]) for r in RECORDED.values()}
    for sc in load_all():
        for c in sc.controllers:
            assert (sc.name, c) in have, (sc.name, c)


@pytest.mark.parametrize("key", sorted(RECORDED))
def test_run_reproduces_bit_for_bit(key, current):
    assert key in current, f"{key} is no longer planned"
    cmp = golden.compare if SAME_MACHINE else golden.within_cross_machine
    diffs = cmp(RECORDED[key], current[key])
    assert not diffs, (
        f"{key} changed ({len(diffs)} values; if intended, run `python tools/golden.py` and "
        "commit it with the reason):\n" + "\n".join(diffs[:20])
    )


def test_compare_sees_a_one_ulp_change():
    import math

    rec = next(iter(RECORDED.values()))
    changed = {**rec, "final_state": list(rec["final_state"]), "metrics": dict(rec["metrics"])}
    x = float.fromhex(changed["final_state"][0])
    changed["final_state"][0] = float.hex(math.nextafter(x, math.inf))
    assert golden.compare(rec, changed) == [golden.compare(rec, changed)[0]]
    assert golden.compare(rec, rec) == []
    k = next(k for k, v in rec["metrics"].items() if isinstance(v, str) and "0x" in v)
    changed = {**rec, "metrics": {**rec["metrics"], k: float.hex(0.5)}}
    assert any(k in d for d in golden.compare(rec, changed))


def test_cross_machine_bound_sees_a_real_change():
    rec = next(iter(RECORDED.values()))
    assert golden.within_cross_machine(rec, rec) == []
    k = next(k for k, v in rec["metrics"].items()
             if isinstance(v, str) and "0x" in v and abs(float.fromhex(v)) > 1.0)  # fmt: skip
    v = float.fromhex(rec["metrics"][k])
    near = {**rec, "metrics": {**rec["metrics"], k: float.hex(v * (1 + 1e-12))}}
    far = {**rec, "metrics": {**rec["metrics"], k: float.hex(v * (1 + 1e-7))}}
    assert golden.within_cross_machine(rec, near) == []
    assert any(k in d for d in golden.within_cross_machine(rec, far))
    other = {**rec, "n_samples": rec["n_samples"] + 1}
    assert golden.within_cross_machine(rec, other)

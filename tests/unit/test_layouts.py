"""The packed-layout declarations (ghvppc._layout) and what is generated from them.

Fast and real: the machinery on small layouts it is given, the package's own layouts
against their generated constant blocks and docs tables (``tools/layouts.py``), and the
result variables' names, units and long names against a record taken before the
layouts were declared (``tests/unit/data/result_variables.json``).
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from ghvppc import _layout
from ghvppc._layout import Layout, LayoutError, entry

ROOT = Path(__file__).resolve().parents[2]


def _tool(name: str):  # type: ignore[no-untyped-def]
    path = ROOT / "tools" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"ghvppc_tool_{name}", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def _small() -> Layout:
    return Layout(
        "demo",
        [
            entry("D_A", "a", "m", "first"),
            entry("D_B", "b", "rad", "a triple", size=3, labels=("x", "y", "z")),
            entry("D_C", "c", "s", "last", tags=("extra",)),
        ],
        start=2,
        size_const="N_DEMO",
    )


# ----------------------------------------------------------------------------- machinery
def test_offsets_follow_declaration_order_from_start() -> None:
    lay = _small()
    assert lay.constants() == {"D_A": 2, "D_B": 3, "D_C": 6, "N_DEMO": 5}
    assert (lay.start, lay.stop, lay.size) == (2, 7, 5)
    assert lay.slice("b") == slice(3, 6)
    assert lay.names == ("a", "b", "c")
    assert all(type(v) is int for v in lay.constants().values())


@pytest.mark.parametrize(
    ("entries", "match"),
    [
        ([entry("X_A", "a"), entry("X_B", "a")], "duplicate entry name 'a'"),
        ([entry("X_A", "a"), entry("X_A", "b")], "duplicate constant 'X_A'"),
        ([], "no entries"),
    ],
)
def test_bad_declarations_are_errors(entries: list, match: str) -> None:
    with pytest.raises(LayoutError, match=match):
        Layout("bad", entries)


def test_size_const_may_not_repeat_an_entry_constant() -> None:
    with pytest.raises(LayoutError, match="duplicate constant 'X_A'"):
        Layout("bad", [entry("X_A", "a")], size_const="X_A")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"const": "lower", "name": "a"}, "ALL_CAPS"),
        ({"const": "X_A", "name": "not an identifier"}, "identifier"),
        ({"const": "X_A", "name": "a", "size": 0}, "positive int"),
        ({"const": "X_A", "name": "a", "size": True}, "positive int"),
        ({"const": "X_A", "name": "a", "size": 3, "labels": ("p", "q")}, "2 labels"),
    ],
)
def test_bad_entries_are_errors(kwargs: dict, match: str) -> None:
    with pytest.raises(LayoutError, match=match):
        entry(**kwargs)


def test_block_size_must_divide() -> None:
    term = Layout("term", [entry("T_A", "a"), entry("T_B", "b")])
    with pytest.raises(LayoutError, match="not a multiple"):
        entry("X_BLOCK", "blk", size=5, block=term)


def test_unknown_names_get_a_close_match_hint() -> None:
    lay = _small()
    with pytest.raises(LayoutError, match=r"no entry 'bb'; did you mean 'b'\?"):
        lay.index("bb")
    with pytest.raises(LayoutError, match=r"unknown entry 'aa'; did you mean 'a'\?"):
        lay.pack({"aa": 1.0, "b": (1, 2, 3), "c": 0.0})


def test_pack_checks_lengths_and_missing_values() -> None:
    lay = _small()
    with pytest.raises(LayoutError, match="'b' takes 3 number"):
        lay.pack({"a": 1.0, "b": (1.0, 2.0), "c": 0.0})
    with pytest.raises(LayoutError, match="no value for 'c'"):
        lay.pack({"a": 1.0, "b": (1.0, 2.0, 3.0)})
    np.testing.assert_array_equal(lay.pack({"a": 1.0}, default=0.5), [1.0, 0.5, 0.5, 0.5, 0.5])
    with pytest.raises(LayoutError, match=r"expected shape \(5,\)"):
        lay.unpack(np.zeros(4))


def test_pack_unpack_round_trip_is_exact() -> None:
    lay = _small()
    rng = np.random.default_rng(8)
    for _ in range(20):
        arr = rng.standard_normal(lay.size) * 10.0 ** rng.integers(-300, 300, lay.size)
        values = lay.unpack(arr)
        assert isinstance(values["a"], float) and isinstance(values["b"], tuple)
        back = lay.pack(values)
        assert back.dtype == np.float64
        np.testing.assert_array_equal(back, arr)  # bit for bit (no arithmetic on the values)
    # the values land where the constants say (relative to start)
    packed = lay.pack({"a": 1.0, "b": (2.0, 3.0, 4.0), "c": 5.0})
    c = lay.constants()
    assert packed[c["D_C"] - lay.start] == 5.0
    assert packed[c["D_B"] + 1 - lay.start] == 3.0


def test_concat_checks_that_parts_abut() -> None:
    a = Layout("a", [entry("A_X", "x")])
    b = Layout("b", [entry("B_Y", "y", size=2)], start=1)
    ab = Layout.concat("ab", [a, b], size_const="N_AB")
    assert ab.constants() == {"A_X": 0, "B_Y": 1, "N_AB": 3}
    assert ab.constant_lines() == [
        "N_AB = 3  # floats in ab"
    ]  # the parts' own modules hold the rest
    gap = Layout("gap", [entry("G_Z", "z")], start=5)
    with pytest.raises(LayoutError, match="starts at 5, expected 3"):
        Layout.concat("bad", [a, b, gap])


def test_verify_rejects_stale_missing_and_non_int_constants() -> None:
    lay = _small()
    good = dict(lay.constants())
    lay.verify(good)
    for bad in (
        {**good, "D_B": 4},
        {k: v for k, v in good.items() if k != "D_C"},
        {**good, "D_A": 2.0},
        {**good, "N_DEMO": True},
    ):
        with pytest.raises(LayoutError, match="out of date"):
            lay.verify(bad)


def test_generated_lines_are_plain_int_assignments() -> None:
    lay = _small()
    ns: dict = {}
    exec("\n".join(lay.constant_lines()), ns)  # noqa: S102 - our own generated source
    ns.pop("__builtins__")
    assert ns == lay.constants()


def test_columns_expand_triples_and_filter_tags() -> None:
    lay = _small()
    cols = lay.columns(tags=())
    assert [c[1] for c in cols] == ["a", "b_x", "b_y", "b_z"]
    assert cols[2] == (4, "b_y", "rad", "a triple (y)")
    assert [c[1] for c in lay.columns(tags=("extra",))][-1] == "c"
    assert [c[1] for c in lay.columns()][-1] == "c"  # no filter: everything exported


def test_markdown_table_lists_every_entry() -> None:
    md = _small().markdown()
    assert "| 3–5 | `D_B` | `b` | `rad` | a triple (x, y, z) |" in md
    assert sum(line.startswith("|") for line in md.splitlines()) == 2 + 3  # head, rule, 3 rows


# ------------------------------------------------------------------- the package's layouts
def _package_layouts() -> list[tuple[str, str, Layout]]:
    tool = _tool("layouts")
    out = []
    for path in tool.targets():
        if path.suffix != ".py":
            continue
        module = tool._module_of(path)
        mod = importlib.import_module(module)
        for line in path.read_text(encoding="utf-8").splitlines():
            m = tool._SRC_OPEN.match(line)
            if m:
                out.append((module, m["name"], getattr(mod, m["name"])))
    return out


def test_generated_blocks_and_docs_tables_are_current() -> None:
    stale = _tool("layouts").stale()
    assert not stale, "stale layout blocks/tables, run `python tools/layouts.py`: " + ", ".join(
        str(p.relative_to(ROOT)) for p in stale
    )


def test_every_declared_constant_is_a_plain_module_int() -> None:
    found = _package_layouts()
    assert {name for _m, name, _l in found} >= {
        "STATE",
        "PLANT_PARAMS",
        "ACTUATOR_STATE",
        "DIAGNOSTICS",
        "HEALTH",
    }
    for module, _name, lay in found:
        ns = vars(importlib.import_module(module))
        for const, value in lay.constants().items():
            assert type(ns[const]) is int and ns[const] == value, (module, const)


def test_regenerating_flag_is_off() -> None:
    assert _layout.REGENERATING is False


def test_state_and_parameter_layouts() -> None:
    from ghvppc.vehicle import layout as L
    from ghvppc.vehicle.params import PlantParams, Uncertainty

    assert L.N_STATE == 18 and L.N_PLANT == 12 and L.N_PARAMS == 52
    assert L.STATE.stop == L.N_STATE and L.PLANT_PARAMS.stop == L.N_PARAMS
    p = PlantParams(uncertainty=Uncertainty.eq28({"mass": 0.1}))
    P = p.pack()
    values = L.PLANT_PARAMS.unpack(P)
    assert values["mass"] == p.vehicle.mass and values["wn"] == p.actuators.wn
    unc = np.asarray(values["uncertainty"]).reshape(L.N_UNC, L.N_UT)
    assert unc[L.U_MASS, L.UT_C] == 0.1
    assert unc[L.U_CY, L.UT_ACOS] == pytest.approx(0.1 * np.cos(0.8 * np.pi), rel=1e-15)
    np.testing.assert_array_equal(L.PLANT_PARAMS.pack(values), P)
    assert values["time_varying"] == 1.0 and PlantParams().pack()[L.P_UNC_VARYING] == 0.0


# ------------------------------------------------------------------------ result variables
def _synthetic_result(is_ppc: bool):  # type: ignore[no-untyped-def]
    from ghvppc.control.diagnostics import N_DIAG
    from ghvppc.results.result import SimulationResult
    from ghvppc.vehicle.layout import N_STATE

    n = 4
    rng = np.random.default_rng(1)
    return SimulationResult(
        t=np.arange(n) * 0.1,
        x=rng.standard_normal((n, N_STATE)),
        cmd=np.zeros((n, 3)),
        cmd_dot=np.zeros((n, 3)),
        u=np.zeros((n, 3)),
        diag=rng.standard_normal((n, N_DIAG)),
        flags=np.zeros(n, dtype=np.int64),
        mach=np.zeros(n),
        qbar=np.zeros(n),
        termination="completed",
        termination_time=0.3,
        dt=0.1,
        is_ppc=is_ppc,
    )


@pytest.mark.parametrize("is_ppc", [False, True])
def test_result_variables_keep_their_names_units_and_long_names(
    is_ppc: bool, tmp_path: Path
) -> None:
    """The record was taken from the exporter before the layouts drove it."""
    from ghvppc.results.result import SimulationResult

    ref = json.loads((ROOT / "tests/unit/data/result_variables.json").read_text())
    want = [tuple(r) for r in ref["ppc" if is_ppc else "non_ppc"]]
    res = _synthetic_result(is_ppc)
    ds = res.to_xarray()
    got = [
        (k, ds[k].attrs.get("units"), ds[k].attrs.get("long_name"))
        for k in [*ds.data_vars, *ds.coords]
    ]
    assert got == want
    # ... and in the netCDF file's attributes
    path = res.save(tmp_path / "r.nc")
    import xarray as xr

    with xr.open_dataset(path) as back:
        got_file = {
            k: (back[k].attrs.get("units"), back[k].attrs.get("long_name")) for k in back.variables
        }
    assert got_file == {k: (u, ln) for k, u, ln in want}
    # the series hold the columns the layouts name
    again = SimulationResult.from_netcdf(path)
    np.testing.assert_array_equal(again.x, res.x)
    from ghvppc.control.diagnostics import DIAGNOSTICS

    for k, name, _u, _ln in DIAGNOSTICS.columns(tags=("ppc",) if is_ppc else ()):
        np.testing.assert_array_equal(ds[name].values, res.diag[:, k])


# ------------------------------------------------------------- literal indices (the counter)
def test_literal_index_counter_counts_what_its_docstring_says(tmp_path: Path) -> None:
    src = tmp_path / "m.py"
    src.write_text(
        "import numpy as np\n"
        "a = x[6]\n"  # index
        "b = result.x[:, 6:9]\n"  # index (slice bound, last axis)
        "c = xdot[12 + k]\n"  # offset from a variable
        "d = x[S_ALPHA + 1]\n"  # offset from a named constant
        "e = np.empty(28)\n"  # size
        "for k in range(18):\n    pass\n"  # size
        "f = x[-1]\n"  # not a layout position
        "g = other[6]\n"  # not a packed array
        "h = np.zeros(3)\n"  # the channel count stays literal
        "i = x[S_ALPHA]\n"  # named: fine
        "j = x[1]  # literal-index: not a layout\n",  # opted out
        encoding="utf-8",
    )
    kinds = sorted(s.kind for s in _tool("literal_index").scan_file(src, tmp_path))
    assert kinds == sorted(
        ["index", "index", "offset-var", "offset-const", "size", "size", "opted-out"]
    )


#: literal sites still allowed in src/ (none: the loop's work array is a layout too)
_ALLOWED: dict[tuple[str, str], int] = {}


def test_no_literal_index_into_packed_arrays_in_src() -> None:
    """``x[6]``, ``12 + k``, ``np.empty(28)``: none left (tools/literal_index.py)."""
    from collections import Counter

    sites = [s for s in _tool("literal_index").scan() if s.kind in ("index", "offset-var", "size")]
    found = Counter((s.path, s.kind) for s in sites)
    extra = {k: n for k, n in found.items() if n > _ALLOWED.get(k, 0)}
    assert not extra, "literal indices of packed arrays: " + "; ".join(
        f"{s.path}:{s.line} {s.text}" for s in sites if (s.path, s.kind) in extra
    )


def test_loop_outputs_declaration_drives_buffers_and_memory_estimate() -> None:
    """The loop's output arrays, their order and the bytes per sample come from one declaration."""
    import dataclasses
    import inspect

    from ghvppc.simulate import engine, loop

    names = [name for name, _, _, _ in engine.LOOP_OUTPUTS]
    assert [f.name for f in dataclasses.fields(engine.LoopBuffers)] == names
    params = list(inspect.signature(loop.run_loop).parameters)
    assert params[-len(names) :] == [f"out_{n}" for n in names]
    for record in engine.RECORDS:
        kept = [record in r for _, _, _, r in engine.LOOP_OUTPUTS]
        buf = engine.LoopBuffers.allocate(7, record=record)
        assert buf.record == record and buf.capacity == 7
        assert [a.shape for a in buf.arrays()] == [
            (7 if k else 0, *s) for (_, s, _, _), k in zip(engine.LOOP_OUTPUTS, kept, strict=True)
        ]
        per_sample = engine.record_sample_bytes(record)
        assert sum(a.nbytes for a in buf.arrays()) == 7 * per_sample
        stacked = engine.LoopBuffers.allocate(5, runs=3, record=record)
        assert sum(a.nbytes for a in stacked.arrays()) == 15 * per_sample
        assert stacked.run(1).record == record
    assert engine.record_sample_bytes("full") == engine.LOOP_SAMPLE_BYTES == 528
    assert engine.record_sample_bytes("summary") == 288
    with pytest.raises(ValueError, match="record must be one of"):
        engine.LoopBuffers.allocate(7, record="none")

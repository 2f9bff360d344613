"""The direct netCDF-4 writer (:func:`ghvppc.results.netcdf.netcdf4_image`, issue #9).

A run's ``timeseries.nc`` is written through h5py directly instead of xarray +
h5netcdf.  These tests hold it to the file h5netcdf writes for the same dataset:
the same HDF5 objects, attributes (with their HDF5 types), filters, chunks and fill
values, and the same dataset when read back by xarray (values, names, units,
attributes, dims, encodings, order) and by :class:`ghvppc.reproduce.figures.SavedRun`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ghvppc.results.netcdf import (
    NetcdfOptions,
    fast_writable,
    netcdf4_image,
    prepare_dataset,
    write_netcdf,
)

h5py = pytest.importorskip("h5py")
xr = pytest.importorskip("xarray")

#: 10 s at 0.005 s = 2001 samples: compressed (at least MIN_COMPRESS_SAMPLES); 1 s: contiguous
OPTIONS = {
    "default": (10.0, NetcdfOptions()),
    "short": (1.0, NetcdfOptions()),
    "plain": (10.0, NetcdfOptions(compress=False)),
    "float32": (10.0, NetcdfOptions(float32=True)),
    "decimated": (10.0, NetcdfOptions(decimate=7)),
}


@pytest.fixture(scope="module")
def runs() -> dict[tuple[str, float], Any]:
    """PPC (67 series) and non-PPC (52) runs, 1 s and 10 s."""
    from ghvppc.simulate.api import simulate

    return {(c, d): simulate("paper-pitch-step", c, duration=d).to_xarray()
            for c in ("nppc", "pid") for d in (1.0, 10.0)}  # fmt: skip


def _reference(ds: Any, path: Path, options: NetcdfOptions) -> Path:
    """The file xarray + h5netcdf writes (what ``write_netcdf`` did before)."""
    from ghvppc.results.io import write_netcdf_atomic

    out, encoding = prepare_dataset(ds, options)
    return write_netcdf_atomic(out, path, engine="h5netcdf", encoding=encoding)


def _hdf5_layout(path: Path) -> list[tuple[Any, ...]]:
    """Every object and attribute of a file, in iteration order, with HDF5 types and layout.

    Object references are replaced by the name of the object they point to;
    ``_NCProperties`` (names the writing software) only by its type class.
    """
    rows: list[tuple[Any, ...]] = []
    with h5py.File(path, "r") as f:

        def attrs(obj: Any, where: str) -> None:
            for name in obj.attrs:
                a = h5py.h5a.open(obj.id, name.encode())
                t = a.get_type()
                kind: tuple[Any, ...] = (type(t).__name__, a.dtype.str, a.get_space().shape)
                if isinstance(t, h5py.h5t.TypeStringID):
                    kind += (t.is_variable_str(), t.get_cset(), t.get_strpad())
                if name == "_NCProperties":
                    rows.append((where, name, kind[0]))
                    continue
                value = obj.attrs[name]
                if name == "REFERENCE_LIST":
                    value = [(f[r].name, int(i)) for r, i in value]
                elif name == "DIMENSION_LIST":
                    value = [[f[r].name for r in refs] for refs in value]
                else:
                    value = np.asarray(value).tolist()
                rows.append((where, name, kind, repr(value)))

        plist = f.id.get_create_plist()
        rows.append(("/", plist.get_version(), f.id.get_access_plist().get_libver_bounds()))
        gcpl = h5py.h5g.open(f.id, b"/").get_create_plist()
        rows.append(("/", gcpl.get_link_creation_order(), gcpl.get_attr_creation_order()))
        attrs(f, "/")
        for name, d in f.items():
            p = d.id.get_create_plist()
            fill = np.zeros(1, d.dtype)
            p.get_fill_value(fill)
            filters = [p.get_filter(i)[:3] for i in range(p.get_nfilters())]
            rows.append((name, d.dtype.str, d.shape, d.maxshape, d.chunks, filters,
                         p.get_layout(), p.get_fill_time(), p.get_alloc_time(), repr(fill),
                         p.get_attr_creation_order(), p.get_obj_track_times()))  # fmt: skip
            rows.append((name, d[()].tobytes()))
            attrs(d, name)
    return rows


@pytest.mark.parametrize("case", sorted(OPTIONS))
@pytest.mark.parametrize("controller", ["nppc", "pid"])
def test_direct_writer_gives_the_h5netcdf_file(
    runs: dict[tuple[str, float], Any], tmp_path: Path, case: str, controller: str
) -> None:
    duration, options = OPTIONS[case]
    ds = runs[(controller, duration)]
    prepared, _ = prepare_dataset(ds, options)
    assert fast_writable(prepared)
    ref = _reference(ds, tmp_path / "ref.nc", options)
    mine = write_netcdf(ds, tmp_path / "mine.nc", options)
    assert _hdf5_layout(mine) == _hdf5_layout(ref)
    with (xr.open_dataset(ref, engine="h5netcdf") as a,
          xr.open_dataset(mine, engine="h5netcdf") as b):  # fmt: skip
        a.load()
        b.load()
        xr.testing.assert_identical(b, a)
        assert list(b.variables) == list(a.variables) and list(b.attrs) == list(a.attrs)
        for name in a.variables:
            assert list(b[name].attrs) == list(a[name].attrs)
            # what xarray read as the encoding (filters, chunks, fill value, dtype), as text:
            # a NaN fill value is not equal to itself
            enc = [repr(sorted((k, v) for k, v in x[name].encoding.items() if k != "source"))
                   for x in (a, b)]  # fmt: skip
            assert enc[1] == enc[0]
        # and the in-memory dataset, exactly (lossless; a float32 file holds the narrowed one)
        xr.testing.assert_identical(b, prepared)


def test_direct_writer_file_reads_back_as_the_run(
    runs: dict[tuple[str, float], Any], tmp_path: Path
) -> None:
    """Through xarray's default engine, SimulationResult and SavedRun alike."""
    from ghvppc.reproduce.figures import SavedRun
    from ghvppc.results.result import SimulationResult

    ds = runs[("nppc", 10.0)]
    path = write_netcdf(ds, tmp_path / "run.nc")
    with xr.open_dataset(path) as back:
        xr.testing.assert_identical(back.load(), ds)
    saved = SavedRun(path)
    assert saved.variables == frozenset(ds.variables)
    assert saved.attrs == ds.attrs
    for name in ds.variables:
        got = saved[name].values
        assert got.dtype == ds[name].dtype
        np.testing.assert_array_equal(got, ds[name].values)
    res = SimulationResult.from_netcdf(path)
    np.testing.assert_array_equal(res.x, SimulationResult.from_xarray(ds).x)


def test_other_datasets_go_through_xarray(tmp_path: Path) -> None:
    """What the direct writer does not cover is still written (by xarray + h5netcdf)."""
    t = np.arange(5.0)
    base = xr.Dataset({"a": ("time", t * 2, {"units": "m"})},
                      coords={"time": ("time", t, {"units": "s"})}, attrs={"k": 1})  # fmt: skip
    assert fast_writable(base)
    others = {
        "two dims": base.assign(b=(("time", "x"), np.zeros((5, 2)))),
        "bool attribute": base.assign_attrs(flag=True),
        "list attribute": base.assign_attrs(v=[1, 2]),
        "bool series": base.assign(b=("time", t > 1)),
        "no time": xr.Dataset({"a": ("x", t)}),
        "no samples": base.isel(time=slice(0, 0)),
    }
    for why, ds in others.items():
        assert not fast_writable(ds), why
    path = write_netcdf(others["two dims"], tmp_path / "x.nc")
    with xr.open_dataset(path) as back:
        xr.testing.assert_identical(back.load(), others["two dims"])


def test_image_of_a_small_dataset_and_atomic_replace(tmp_path: Path) -> None:
    t = np.linspace(0.0, 1.0, 4)
    ds = xr.Dataset({"a": ("time", [1.0, np.nan, 3.0, 4.0], {"units": "m"}),
                     "n": ("time", np.array([0, 1, 2, 3], np.int8))},
                    coords={"time": ("time", t, {"units": "s"})},
                    attrs={"s": "é", "i": 3, "x": 0.5})  # fmt: skip
    data = netcdf4_image(ds)
    assert data[:8] == b"\x89HDF\r\n\x1a\n"
    target = tmp_path / "d.nc"
    target.write_bytes(b"old")
    write_netcdf(ds, target)
    assert [p.name for p in tmp_path.iterdir()] == ["d.nc"]  # no temporary left
    with xr.open_dataset(target) as back:
        xr.testing.assert_identical(back.load(), ds)


@pytest.mark.parametrize("controller", ["nppc", "pid"])
def test_run_series_is_the_dataset_without_xarray(tmp_path: Path, controller: str) -> None:
    """``SimulationResult.series`` holds what ``to_xarray`` holds, and writes the same file.

    The names in order, the values (same arrays, same dtypes), the variable and file
    attributes (with the tracked status added as ``ScenarioResult.to_xarray`` adds it, the
    way a reproduction's job does); written by ``write_netcdf`` with every storage option,
    the file is the one of the Dataset (every HDF5 object, attribute, filter, value).
    """
    from ghvppc.simulate.api import run_metrics, simulate, tracking_attrs

    result = simulate("paper-pitch-step", controller, duration=10.0)
    ref = result.to_xarray()
    series = result.series()
    series.attrs.update(tracking_attrs(run_metrics(series, result.info)))
    assert list(series.variables) == list(ref.variables)
    assert list(series.data_vars) == list(ref.data_vars)
    assert list(series.coords) == list(ref.coords) and series.sizes == dict(ref.sizes)
    assert series.attrs == ref.attrs and list(series.attrs) == list(ref.attrs)
    for name, var in ref.variables.items():
        mine = series[name]
        assert mine.dims == var.dims and mine.attrs == var.attrs
        assert mine.dtype == var.dtype and np.array_equal(mine.values, var.values, equal_nan=True)
    xr.testing.assert_identical(series.to_xarray(), ref)
    for case, (_duration, options) in OPTIONS.items():
        a = write_netcdf(ref, tmp_path / f"ref-{case}.nc", options)
        b = write_netcdf(series, tmp_path / f"series-{case}.nc", options)
        assert _hdf5_layout(b) == _hdf5_layout(a), case

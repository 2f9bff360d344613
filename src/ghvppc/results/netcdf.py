"""netCDF output of a run: compressed (lossless) by default, optionally decimated or float32."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ghvppc.results.io import write_bytes_atomic, write_netcdf_atomic
from ghvppc.results.series import RunSeries

__all__ = [
    "MIN_COMPRESS_SAMPLES",
    "ZLIB_LEVEL",
    "NetcdfOptions",
    "fast_writable",
    "netcdf4_image",
    "prepare_dataset",
    "write_netcdf",
]

#: zlib level of the compressed files (lossless).  With the shuffle filter, level 1 gives
#: files 1 % larger than level 4 for about 40 % less zlib time (measured on the 41 runs of
#: a reproduction: 61.0 vs 60.4 MB; docs/speed-reproduce.md)
ZLIB_LEVEL = 1
#: fewer samples than this are stored contiguous, unfiltered: HDF5's per-variable chunk
#: index (~1.5 kB) outweighs what zlib saves (measured: 201 samples 143 kB plain, 239 kB
#: compressed; 3001 samples 1.29 MB plain, 0.77 MB compressed)
MIN_COMPRESS_SAMPLES = 1000


@dataclass(frozen=True)
class NetcdfOptions:
    """How a run's time series is written.

    Attributes
    ----------
    compress : bool
        HDF5 zlib + shuffle filters (lossless; default on), one chunk per variable,
        for series of at least :data:`MIN_COMPRESS_SAMPLES` samples.
    decimate : int
        Keep every ``decimate``-th sample, and always the last one (the state at
        termination); 1 keeps all.
    float32 : bool
        Store the float64 series as float32 (about 7 significant digits; the time
        coordinate stays float64).  Lossy: metrics are computed before this.
    """

    compress: bool = True
    decimate: int = 1
    float32: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.decimate, bool) or not isinstance(self.decimate, int):
            raise ValueError(f"decimate must be an integer, got {self.decimate!r}")
        if not 1 <= self.decimate <= 1_000_000:
            raise ValueError(f"decimate must be in [1, 1000000], got {self.decimate}")

    def describe(self) -> str:
        """What the files hold, in words (for reports)."""
        parts = ["zlib+shuffle compressed" if self.compress else "uncompressed"]
        parts.append("every sample" if self.decimate == 1 else f"every {self.decimate}th sample")
        parts.append("float32" if self.float32 else "float64")
        return ", ".join(parts)


def prepare_dataset(ds: Any, options: NetcdfOptions) -> tuple[Any, dict[str, Any]]:
    """The dataset to write (decimated, narrowed) and its per-variable encoding."""
    import numpy as np

    ds = ds.copy()  # the caller's dataset (attributes, encodings) is left as it is
    for name in ds.variables:  # an encoding kept from a file read back must not apply
        ds.variables[name].encoding = {}
    if options.decimate > 1 and ds.sizes.get("time", 0) > 1:
        n = int(ds.sizes["time"])
        keep = np.unique(np.r_[np.arange(0, n, options.decimate), n - 1])
        ds = ds.isel(time=keep)
        ds.attrs["stored_decimation"] = options.decimate
    if options.float32:
        for name in list(ds.data_vars):
            if ds[name].dtype == np.float64:
                ds[name] = ds[name].astype(np.float32)
        ds.attrs["stored_dtype"] = "float32"
    return ds, _encoding(ds, options)


def _encoding(ds: Any, options: NetcdfOptions) -> dict[str, Any]:
    """Per-variable encoding of a prepared dataset (zlib + shuffle, one chunk per series)."""
    encoding: dict[str, Any] = {}
    n = int(ds.sizes.get("time", 0))
    if options.compress and n >= MIN_COMPRESS_SAMPLES:
        chunk = (min(n, 1 << 20),)
        for name in [*ds.data_vars, *ds.coords]:
            if ds[name].dims == ("time",):
                encoding[name] = {"zlib": True, "complevel": ZLIB_LEVEL, "shuffle": True,
                                  "chunksizes": chunk}  # fmt: skip
    return encoding


def write_netcdf(
    ds: Any, path: str | os.PathLike[str], options: NetcdfOptions | None = None
) -> Path:
    """Write ``ds`` atomically as netCDF-4/HDF5, compressed by default.

    A run's dataset (every variable on the one ``time`` dimension, numeric, with
    scalar attributes) is written by :func:`netcdf4_image` through h5py directly,
    in the layout h5netcdf gives it (about 3-8x less time per file); anything else
    goes through xarray and h5netcdf.  Either way the file is rendered in memory,
    then written with one ordinary write to a temporary file in the same folder
    and renamed onto ``path``.  ``ds`` may also be a
    :class:`~ghvppc.results.series.RunSeries` (:meth:`SimulationResult.series
    <ghvppc.results.result.SimulationResult.series>`): stored every sample in float64,
    it is written without xarray (otherwise through its Dataset).
    """
    opts = options or NetcdfOptions()
    if isinstance(ds, RunSeries):  # a run's series without xarray (SimulationResult.series)
        if opts.decimate == 1 and not opts.float32 and fast_writable(ds):
            return write_bytes_atomic(path, netcdf4_image(ds, _encoding(ds, opts)))
        ds = ds.to_xarray()
    out, encoding = prepare_dataset(ds, opts)
    if not fast_writable(out):
        # rendered in memory, then one ordinary write: a full disk is one OSError (ENOSPC),
        # not an HDF5 error cascade (and, in a worker, a crash)
        return write_netcdf_atomic(out, path, engine="h5netcdf", encoding=encoding)
    data = netcdf4_image(out, encoding)
    return write_bytes_atomic(path, data)


# =========================================================================== h5py writer
#: dtype kinds the direct writer stores (bool, strings, dates, objects go through xarray)
_FAST_KINDS = frozenset("fiu")


def _attr_ok(value: Any) -> bool:
    import numpy as np

    if isinstance(value, (bool, np.bool_)):
        return False  # xarray has its own rules for these: leave them to it
    return isinstance(value, (str, int, float, np.integer, np.floating))


def fast_writable(ds: Any) -> bool:
    """Whether :func:`netcdf4_image` writes ``ds`` the way xarray + h5netcdf would.

    True for a dataset whose variables (at least one besides the coordinate) are all
    one-dimensional on a ``time`` dimension of at least one sample, with ``time`` its
    only coordinate, float or integer dtypes, and attributes (of the dataset and of
    each variable) that are strings, integers or floats, none of them an encoding
    attribute (``_FillValue``, ``scale_factor``, ``add_offset``, ``dtype``, ``calendar``,
    ``coordinates``, ``missing_value``, ``_Unsigned``).
    """
    import numpy as np

    if set(ds.dims) != {"time"} or list(ds.coords) != ["time"] or len(ds.data_vars) == 0:
        return False
    if ds.sizes["time"] < 1:
        return False
    if not all(isinstance(k, str) and not k.startswith("_") and _attr_ok(v)
               for k, v in ds.attrs.items()):  # fmt: skip
        return False
    reserved = {"_FillValue", "scale_factor", "add_offset", "dtype", "calendar",
                "coordinates", "missing_value", "_Unsigned"}  # fmt: skip
    for name, var in ds.variables.items():
        if not isinstance(name, str) or "/" in name or var.dims != ("time",):
            return False
        if np.dtype(var.dtype).kind not in _FAST_KINDS:
            return False
        for k, v in var.attrs.items():
            if not isinstance(k, str) or not _attr_ok(v) or k.startswith("_"):
                return False
            if k in reserved:
                return False
    return True


def _set_attr(attrs: Any, key: str, value: Any) -> None:
    """One attribute as h5netcdf stores it: a string as a scalar UTF-8 string, a number
    as a one-element array (as netCDF-C does)."""
    import numpy as np

    if isinstance(value, str):
        attrs[key] = value
    else:
        attrs[key] = np.atleast_1d(value)


class _AttrWriter:
    """:func:`_set_attr` through h5py's low-level API, with the HDF5 types made once.

    The same HDF5 calls as ``attrs[key] = value`` (``h5a.create`` with the logical type
    and the dataspace of the value, ``write`` with the in-memory type) without the
    high-level layer's per-call conversions, which cost about 4x the calls themselves
    at 290 attributes per file.  Names that are not ASCII go through h5py's ``attrs``.
    """

    def __init__(self) -> None:
        import h5py

        self._h5py = h5py
        self._types: dict[Any, tuple[Any, Any, Any]] = {}
        self._str = h5py.string_dtype()

    def _kind(self, dtype: Any, shape: tuple[int, ...]) -> tuple[Any, Any, Any]:
        key = (dtype, shape)
        made = self._types.get(key)
        if made is None:
            h5t, h5s = self._h5py.h5t, self._h5py.h5s
            made = (h5t.py_create(dtype, logical=True), h5t.py_create(dtype),
                    h5s.create_simple(shape))  # fmt: skip
            self._types[key] = made
        return made

    def set(self, obj: Any, key: str, value: Any) -> None:
        """Store ``value`` as attribute ``key`` of the h5py object ``obj`` (new name)."""
        import numpy as np

        if not key.isascii():
            _set_attr(obj.attrs, key, value)
            return
        if isinstance(value, str):
            data = np.asarray(value, dtype=self._str)
            htype, mtype, space = self._kind(self._str, ())
        else:
            data = np.atleast_1d(value)
            htype, mtype, space = self._kind(data.dtype, data.shape)
        attr = self._h5py.h5a.create(obj.id, key.encode("ascii"), htype, space)
        try:
            attr.write(data, mtype=mtype)
        finally:
            attr.close()


#: zlib strategy of the chunks written by :func:`netcdf4_image` (the deflate filter's
#: level is recorded as ZLIB_LEVEL): run-length matches only.  On the shuffled float64
#: bytes of a reproduction's 41 runs: 0.78 s instead of 1.32 s of zlib for 54.9 instead
#: of 52.6 MB (docs/speed-reproduce.md, session 5)
ZLIB_STRATEGY_NAME = "Z_RLE"


def _deflated_chunk(values: Any, level: int) -> bytes:
    """The chunk HDF5's shuffle + deflate filters store for ``values`` (one whole chunk).

    Shuffle: the bytes regrouped by their position within the element (HDF5's shuffle
    filter); deflate: a zlib stream (what its deflate filter writes, read back by any
    netCDF-4 reader), here with zlib's run-length strategy.
    """
    import zlib

    import numpy as np

    size = values.dtype.itemsize
    raw = values.reshape(-1).view(np.uint8).reshape(-1, size).T if size > 1 else values
    comp = zlib.compressobj(level, zlib.DEFLATED, 15, 8, getattr(zlib, ZLIB_STRATEGY_NAME))
    return comp.compress(np.ascontiguousarray(raw).data) + comp.flush()


def netcdf4_image(ds: Any, encoding: dict[str, Any] | None = None) -> bytes:
    """The netCDF-4 file of a :func:`fast_writable` dataset, as bytes (h5py, in memory).

    The objects are those h5netcdf 1.x writes for the same dataset through
    ``xarray.Dataset.to_netcdf(engine="h5netcdf", encoding=...)``: link and attribute
    creation order tracked; ``time`` a dimension scale (``CLASS``, ``NAME``,
    ``REFERENCE_LIST``, ``_Netcdf4Dimid = 0``) that every other variable lists in its
    ``DIMENSION_LIST``; ``_Netcdf4Coordinates = [0]`` on every variable; float
    variables with a NaN ``_FillValue`` (attribute and fill value), integers without;
    numeric attributes as one-element arrays, strings as scalar UTF-8 strings; the
    variables in the dataset's order, attributes in their order, ``_NCProperties`` on
    the root group.  ``encoding`` (per variable, as :func:`prepare_dataset` gives it)
    may set ``zlib``, ``complevel``, ``shuffle`` and ``chunksizes``; a variable without
    one is stored contiguous and unfiltered.
    """
    import secrets

    import h5py
    import numpy as np

    from ghvppc import __version__

    encoding = encoding or {}
    n = int(ds.sizes["time"])
    # the core driver keeps the whole file in memory (nothing is written to the name,
    # which is unique so that HDF5 never sees two open files of one name)
    name = f"ghvppc-netcdf-{os.getpid()}-{secrets.token_hex(8)}.nc"
    f = h5py.File(name, "w", driver="core", backing_store=False, track_order=True)
    attrs = _AttrWriter()
    space = h5py.h5s.create_simple((n,))
    made_like: dict[tuple[str, bool], tuple[Any, Any, Any]] = {}
    try:

        def create(name: str, var: Any) -> Any:
            values = np.ascontiguousarray(var.values)
            enc = encoding.get(name, {})
            chunks = tuple(enc.get("chunksizes") or (n,))
            direct = bool(enc.get("zlib")) and bool(enc.get("shuffle", True)) and chunks == (n,)
            key = (values.dtype.str, bool(enc.get("zlib")))
            if key in made_like and made_like[key][2] == enc:
                # the type and creation properties of the first one of this kind
                tid, dcpl, _ = made_like[key]
                dsid = h5py.h5d.create(f.id, None, tid, space, dcpl=dcpl)
            else:
                kw: dict[str, Any] = {"track_order": True}
                if values.dtype.kind == "f":
                    kw["fillvalue"] = values.dtype.type(np.nan)
                if enc.get("zlib"):
                    kw.update(compression="gzip", compression_opts=int(enc.get("complevel", 4)),
                              shuffle=bool(enc.get("shuffle", True)), chunks=chunks)  # fmt: skip
                # anonymous: linked in the dataset's order below (link creation order is
                # the variables' order when read back)
                dsid = f.create_dataset(None, shape=(n,), dtype=values.dtype, **kw).id
                made_like[key] = (dsid.get_type(), dsid.get_create_plist(), enc)
            if direct:  # the filters' output, written as the one chunk
                level = int(enc.get("complevel", 4))
                dsid.write_direct_chunk((0,), _deflated_chunk(values, level), 0)
            else:
                dsid.write(h5py.h5s.ALL, h5py.h5s.ALL, values)
            return h5py.Dataset(dsid)

        tvar = ds.variables["time"]
        tds = create("time", tvar)
        tds.attrs["_Netcdf4Dimid"] = np.int32(0)
        h5py.h5ds.set_scale(tds.id, b"time")
        made = {}
        for name, var in ds.variables.items():
            if name == "time":
                continue
            dset = create(name, var)
            attrs.set(dset, "_Netcdf4Coordinates", np.int32(0))
            if dset.dtype.kind == "f":
                attrs.set(dset, "_FillValue", dset.dtype.type(np.nan))
            for k, v in var.attrs.items():
                attrs.set(dset, k, v)
            h5py.h5ds.attach_scale(dset.id, tds.id, 0)
            made[name] = dset
        attrs.set(tds, "_Netcdf4Coordinates", np.int32(0))
        if tds.dtype.kind == "f":
            attrs.set(tds, "_FillValue", tds.dtype.type(np.nan))
        for k, v in tvar.attrs.items():
            attrs.set(tds, k, v)
        made["time"] = tds
        for name in ds.variables:
            f[name] = made[name]
        for k, v in ds.attrs.items():
            attrs.set(f, k, v)
        props = (f"version=2,ghvppc={__version__},hdf5={h5py.version.hdf5_version},"
                 f"h5py={h5py.__version__}")  # fmt: skip
        f.attrs["_NCProperties"] = np.array(
            props, dtype=h5py.string_dtype(encoding="ascii", length=len(props))
        )
        f.flush()
        return bytes(f.id.get_file_image())
    finally:
        f.close()

"""netCDF output of a run: compressed (lossless) by default, optionally decimated or float32."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ghvppc.results.io import write_netcdf_atomic

__all__ = [
    "MIN_COMPRESS_SAMPLES",
    "ZLIB_LEVEL",
    "NetcdfOptions",
    "prepare_dataset",
    "write_netcdf",
]

#: zlib level of the compressed files (lossless; 4 is the usual size/speed balance)
ZLIB_LEVEL = 4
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
    encoding: dict[str, Any] = {}
    n = int(ds.sizes.get("time", 0))
    if options.compress and n >= MIN_COMPRESS_SAMPLES:
        chunk = (min(n, 1 << 20),)
        for name in [*ds.data_vars, *ds.coords]:
            if ds[name].dims == ("time",):
                encoding[name] = {"zlib": True, "complevel": ZLIB_LEVEL, "shuffle": True,
                                  "chunksizes": chunk}  # fmt: skip
    return ds, encoding


def write_netcdf(
    ds: Any, path: str | os.PathLike[str], options: NetcdfOptions | None = None
) -> Path:
    """Write ``ds`` atomically as netCDF-4/HDF5 (h5netcdf), compressed by default."""
    out, encoding = prepare_dataset(ds, options or NetcdfOptions())
    # rendered in memory, then one ordinary write: a full disk is one OSError (ENOSPC),
    # not an HDF5 error cascade (and, in a worker, a crash)
    return write_netcdf_atomic(out, path, engine="h5netcdf", encoding=encoding)

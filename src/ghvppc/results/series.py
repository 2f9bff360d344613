"""A run's series and attributes as plain arrays: the part of a Dataset its files need.

:meth:`ghvppc.results.result.SimulationResult.series` gives the variables, in order,
with their attributes, exactly as :meth:`~ghvppc.results.result.SimulationResult.to_xarray`
puts them into an :class:`xarray.Dataset`, without xarray.  A reproduction's worker
writes ``timeseries.nc`` (:func:`ghvppc.results.netcdf.write_netcdf`) and computes the
metrics (which read ``variables``, ``[name].values`` and ``attrs``) from it: importing
xarray costs a worker about 0.7 s of CPU, and its first Dataset another 0.5 s (xarray
looks for dask among the array types, which imports ``dask.array``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["RunSeries", "Series"]


class Series:
    """One variable on the ``time`` dimension: ``values`` and ``attrs``."""

    __slots__ = ("attrs", "values")

    dims: tuple[str, ...] = ("time",)

    def __init__(self, values: NDArray[Any], attrs: Mapping[str, Any]) -> None:
        self.values = np.asarray(values)
        self.attrs = dict(attrs)

    @property
    def dtype(self) -> np.dtype[Any]:
        """The values' dtype."""
        return self.values.dtype


class RunSeries:
    """The series of one run: data variables, the ``time`` coordinate and the attributes.

    Duck-types the part of :class:`xarray.Dataset` that the direct netCDF writer
    (:func:`ghvppc.results.netcdf.netcdf4_image`) and :mod:`ghvppc.metrics` use:
    ``variables`` (data variables in order, then ``time``, as in the Dataset),
    ``data_vars``, ``coords``, ``dims``, ``sizes``, ``attrs`` and ``run[name]``.
    :meth:`to_xarray` gives the Dataset.
    """

    def __init__(self, data: Mapping[str, Series], time: Series, attrs: Mapping[str, Any]) -> None:
        if "time" in data:
            raise ValueError("'time' is the coordinate, not a data variable")
        self.data_vars: dict[str, Series] = dict(data)
        self.coords: dict[str, Series] = {"time": time}
        self.variables: dict[str, Series] = {**self.data_vars, "time": time}
        self.attrs: dict[str, Any] = dict(attrs)
        n = int(time.values.shape[0])
        self.sizes: dict[str, int] = {"time": n}
        self.dims: dict[str, int] = {"time": n}

    def __getitem__(self, name: str) -> Series:
        return self.variables[name]

    def __contains__(self, name: object) -> bool:
        return name in self.variables

    def to_xarray(self) -> Any:
        """The :class:`xarray.Dataset` of these series (what ``to_xarray`` of the run gives)."""
        import xarray as xr

        t = self.coords["time"]
        return xr.Dataset(
            {k: ("time", v.values, dict(v.attrs)) for k, v in self.data_vars.items()},
            coords={"time": ("time", t.values, dict(t.attrs))},
            attrs=dict(self.attrs),
        )

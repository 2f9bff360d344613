"""On-disk layout of a campaign, checkpoints and the manifest.

``DIR/``

* ``manifest.json`` -- what the campaign is (scenario, controllers, runs, seed,
  dispersions, series settings, package version, batch size);
* ``parts/part-BBBBB.parquet`` -- the per-run rows of batch ``B`` (the checkpoint:
  a batch is done when its part exists);
* ``series/batch-BBBBB.nc`` -- decimated time series of batch ``B``, dims
  ``(run, controller, time)``, float32, netCDF3 (64-bit offset, written with
  scipy: for many small files far cheaper than HDF5); open them all lazily
  with :func:`open_series` (xarray + Dask);
* ``runs.parquet`` -- every row, sorted by run then controller (written at the end);
* ``summary.md``, ``summary.json``, ``plots/`` -- see :mod:`ghvppc.campaign.summary`.

Every file is written to a temporary name in its folder and renamed into place
(:mod:`ghvppc.results.io`), so a kill at any moment leaves either the complete
file or none; stale temporaries are removed on resume.  The series file of a
batch is written before its part, so a part implies its series.

Every part and series file proves that it belongs before it is used: it
carries the campaign identity (:func:`campaign_identity`, a SHA-256 of what the
manifest compares plus the batch size), its batch index, its run range, its row
count and a checksum of its content (:func:`table_digest`,
:func:`series_digest`).  A file that does not prove it (foreign, copied over
another batch, truncated, edited, a stray extra batch) is moved to
``DIR/rejected/`` -- never deleted, never used -- and its batch is recomputed.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import logging
import math
import os
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ghvppc.results.io import atomic_path, write_bytes_atomic, write_text_atomic

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd
    import pyarrow as pa
    import xarray as xr

    from ghvppc.campaign.worker import BatchOutput

log = logging.getLogger(__name__)

__all__ = [
    "COMPARED_KEYS",
    "FORMAT",
    "campaign_identity",
    "series_digest",
    "table_digest",
    "LEADING_COLUMNS",
    "CampaignError",
    "CampaignStore",
    "SeriesArrays",
    "first_difference",
    "normalise_table",
    "open_series",
    "read_runs",
]

MANIFEST = "manifest.json"
FORMAT = "ghvppc-campaign/2"
#: key of the identity record in a part's Parquet schema metadata
PART_META_KEY = b"ghvppc"
#: names a campaign writes in its folder (a folder holding any of them needs a manifest)
CAMPAIGN_ENTRIES: tuple[str, ...] = (
    "parts", "series", "runs.parquet", "summary.md", "summary.json", "percentiles.csv",
)  # fmt: skip
#: manifest entries that must match for ``--resume``
COMPARED_KEYS: tuple[str, ...] = (
    "format", "package_version", "case", "controllers", "runs", "seed", "dispersions", "series",
)  # fmt: skip
#: first columns of the run table, in this order
LEADING_COLUMNS: tuple[str, ...] = (
    "run", "controller", "termination", "termination_time", "error",
    "finished", "in_range", "in_bounds", "success",
)  # fmt: skip
_BOOL = ("finished", "in_range", "success")


class CampaignError(RuntimeError):
    """A campaign cannot start or resume (one-line message)."""


def _short(v: Any, limit: int = 60) -> str:
    s = json.dumps(v, sort_keys=True, default=str)
    return s if len(s) <= limit else s[: limit - 3] + "..."


def first_difference(a: Any, b: Any, path: str = "") -> str | None:
    """Path and values of the first difference between two JSON-like values (or ``None``)."""
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        for k in sorted(set(a) | set(b), key=str):
            p = f"{path}.{k}" if path else str(k)
            if k not in a:
                return f"{p}: absent in the manifest, now {_short(b[k])}"
            if k not in b:
                return f"{p}: {_short(a[k])} in the manifest, now absent"
            d = first_difference(a[k], b[k], p)
            if d is not None:
                return d
        return None
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        if len(a) != len(b):
            return f"{path}: {_short(a)} in the manifest, now {_short(b)}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            d = first_difference(x, y, f"{path}.{i}")
            if d is not None:
                return d
        return None
    if a != b and not (
        isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)
    ):
        return f"{path}: {_short(a)} in the manifest, now {_short(b)}"
    return None


def _jsonable(obj: Any) -> Any:
    """Round-trip through JSON (tuples become lists, as in the stored manifest)."""
    return json.loads(json.dumps(obj, sort_keys=True, default=str))


def campaign_identity(manifest: Mapping[str, Any]) -> str:
    """SHA-256 (hex) of what makes a campaign: the compared manifest keys and the batch size."""
    ident = {k: manifest.get(k) for k in COMPARED_KEYS}
    ident["batch_size"] = manifest.get("batch_size")
    text = json.dumps(_jsonable(ident), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def table_digest(table: pd.DataFrame) -> str:
    """SHA-256 of a normalised run table: column names, dtypes and every value."""
    import pandas as pd

    h = hashlib.sha256()
    names = [[str(c) for c in table.columns], [str(t) for t in table.dtypes]]
    h.update(json.dumps(names).encode())
    rows = pd.util.hash_pandas_object(table, index=False).to_numpy()
    h.update(np.ascontiguousarray(rows).tobytes())
    return h.hexdigest()


def series_digest(ds: xr.Dataset) -> str:
    """SHA-256 of a batch's series: run, controller and time coordinates, every variable."""
    return _series_checksum(ds["run"].values, [str(c) for c in ds["controller"].values],
                            ds["time"].values,
                            {str(v): ds[v].values for v in ds.data_vars})  # fmt: skip


def _series_checksum(runs: Any, controllers: Sequence[str], time: Any,
                     data: Mapping[str, Any]) -> str:  # fmt: skip
    """:func:`series_digest` of the arrays of a batch's series (no Dataset needed)."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(np.asarray(runs, dtype=np.int64)).tobytes())
    h.update(json.dumps([str(c) for c in controllers]).encode())
    h.update(np.ascontiguousarray(np.asarray(time, dtype=np.float64)).tobytes())
    for name in sorted(data):
        a = np.asarray(data[name], dtype=np.float32)
        nan = np.isnan(a)
        if nan.any():  # one NaN bit pattern (no copy when there is no NaN: the same bytes)
            a = np.where(nan, np.float32(np.nan), a)
        h.update(name.encode() + str(a.shape).encode())
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


# ----------------------------------------------------------------------------- table
def normalise_table(df: pd.DataFrame, controllers: Sequence[str] | None = None) -> pd.DataFrame:
    """Canonical dtypes, column order and row order of a run table.

    Strings stay strings (missing = ``None``), every other metric becomes
    float64 (missing = NaN), ``in_bounds`` is nullable boolean; rows are sorted by
    run and controller (in ``controllers`` order when given).  The result does
    not depend on how the rows were partitioned into batches.
    """
    import pandas as pd

    out: dict[str, Any] = {}
    n = len(df)
    for col in df.columns:
        s = df[col]
        kind = s.dtype.kind
        if col == "run":
            out[col] = s.astype(np.int64).to_numpy()
        elif col in ("controller", "termination", "error"):
            out[col] = _strings(s, "" if col == "error" else None)
        elif col in _BOOL:
            out[col] = s.fillna(False).astype(bool).to_numpy() if kind != "b" else s.to_numpy()
        elif col == "in_bounds":
            vals = s.astype(object).where(s.notna(), None).tolist()
            out[col] = pd.array([None if v is None else bool(v) for v in vals], dtype="boolean")
        elif kind in "fiub":
            out[col] = s.to_numpy(dtype=np.float64, na_value=np.nan)
        elif any(isinstance(v, str) for v in s.tolist()):
            out[col] = _strings(s, None)
        else:
            out[col] = np.array(
                [math.nan if _missing(v) else float(v) for v in s.tolist()], dtype=np.float64
            )
    cols = [c for c in LEADING_COLUMNS if c in out]
    cols += sorted(c for c in out if c.startswith("draw."))
    cols += sorted(c for c in out if c not in cols)
    table = pd.DataFrame({c: out[c] for c in cols}, index=pd.RangeIndex(n))
    order = {c: i for i, c in enumerate(controllers or [])}
    key = [order.get(c, len(order)) for c in table["controller"]] if n else []
    table["_c"] = key
    table = table.sort_values(["run", "_c", "controller"], kind="mergesort").drop(columns="_c")
    return table.reset_index(drop=True)


def _strings(s: pd.Series, missing: str | None) -> np.ndarray:
    """Object array of ``str`` values, ``missing`` where absent."""
    return np.array([missing if _missing(v) else str(v) for v in s.tolist()], dtype=object)


def _missing(v: Any) -> bool:
    if v is None:
        return True
    try:
        import pandas as pd

        return bool(pd.isna(v)) if not isinstance(v, str | bytes) else False
    except (TypeError, ValueError):
        return False


def read_runs(path: str | Path) -> pd.DataFrame:
    """The run table of a campaign folder (``runs.parquet``, else the verified parts)."""
    p = Path(path)
    if p.is_dir():
        if (p / "runs.parquet").is_file():
            p = p / "runs.parquet"
        else:
            store = CampaignStore(p)
            store.bind(store.require_manifest())
            return store.read_table()
    import pandas as pd

    return pd.read_parquet(p)


def _have_dask() -> bool:
    import importlib.util

    return importlib.util.find_spec("dask") is not None


def open_series(path: str | Path, chunks: Any = "auto", *, lazy: bool = True) -> xr.Dataset:
    """Every batch's time series as one Dataset (dims run, controller, time).

    Only the files that prove they belong to the campaign of ``DIR/manifest.json``
    (identity, batch, runs and, with ``verify``, checksum) are used; any other
    file raises :class:`CampaignError`.  With Dask installed the Dataset is
    lazy (one chunk per file); without it (the plain install) the files are
    read into memory.

    Parameters
    ----------
    path : str or Path
        The campaign folder (or its ``series`` folder).
    chunks : optional
        Dask chunks (default one chunk per file); ignored without Dask.
    lazy : bool
        ``False``: read the files into memory even with Dask installed (the
        summary's plot reads every value once: no Dask import, no task graph).
    """
    import xarray as xr

    p = Path(path)
    root = p if (p / "series").is_dir() or (p / "manifest.json").is_file() else p.parent
    store = CampaignStore(root)
    manifest = store.read_manifest()
    folder = store.series
    files = sorted(folder.glob("batch-*.nc"))
    if not files:
        raise CampaignError(f"no series files in {str(folder)!r}")
    if manifest is not None:
        store.bind(manifest)
        bs = int(manifest.get("batch_size") or 0)
        runs = int(manifest.get("runs") or 0)
        for f in files:
            b = _batch_index(f)
            rng = range(b * bs, min(runs, (b + 1) * bs)) if b is not None and bs else range(0)
            why = store.verify_series(b if b is not None else -1, rng, full=False)
            if why is not None:
                raise CampaignError(f"series file {str(f)!r} does not belong: {why}")
    opts: dict[str, Any] = dict(
        combine="nested", concat_dim="run", data_vars="minimal", coords="minimal",
        compat="override", join="exact",
    )  # fmt: skip
    if lazy and _have_dask():
        return xr.open_mfdataset(
            [str(f) for f in files], parallel=False,
            chunks={} if chunks == "auto" else chunks, **opts,
        )  # fmt: skip
    parts = []
    for f in files:
        with xr.open_dataset(f, engine="scipy") as ds:
            parts.append(ds.load())
    return xr.combine_nested(parts, concat_dim="run", data_vars="minimal", coords="minimal",
                             compat="override", join="exact")  # fmt: skip


def _batch_index(path: Path) -> int | None:
    """``B`` of ``part-BBBBB.parquet`` / ``batch-BBBBB.nc`` (``None`` if not such a name)."""
    stem = path.name.split(".", 1)[0]
    head, _, digits = stem.partition("-")
    if head not in ("part", "batch") or not digits.isdigit() or len(digits) < 5:
        return None
    return int(digits)


# ----------------------------------------------------------------------------- store
@dataclass(frozen=True)
class SeriesArrays:
    """A campaign's series in memory as plain arrays (what :func:`open_series` reads).

    Attributes
    ----------
    runs : ndarray
        Run indices, int64, ``(n_run,)``.
    controllers : tuple of str
        Controllers, in the campaign's order.
    time : ndarray
        The series time grid, s, ``(n_time,)``.
    data : dict of ndarray
        ``{variable: (n_run, n_controller, n_time) float32}`` (NaN where absent).
    """

    runs: np.ndarray
    controllers: tuple[str, ...]
    time: np.ndarray
    data: dict[str, np.ndarray]

    def to_dataset(self) -> xr.Dataset:
        """The same values as an xarray Dataset (dims run, controller, time)."""
        import xarray as xr

        return xr.Dataset(
            {v: (("run", "controller", "time"), a) for v, a in self.data.items()},
            coords={"run": ("run", self.runs),
                    "controller": ("controller", np.array(self.controllers, dtype=object)),
                    "time": ("time", self.time)},
        )  # fmt: skip


class CampaignStore:
    """The files of one campaign folder.

    Parameters
    ----------
    root : str or Path
        The campaign folder (created on demand).
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.parts = self.root / "parts"
        self.series = self.root / "series"
        self.rejected = self.root / "rejected"
        #: the campaign identity files must carry (set by :meth:`bind`)
        self.identity: str | None = None
        #: the normalised rows of every batch this object wrote (what its part holds):
        #: :meth:`read_table` of those batches concatenates them instead of reading
        #: the parts back
        self._tables: dict[int, pd.DataFrame] = {}
        #: series of the batches written here kept in memory (:meth:`keep_series`)
        self._series: dict[int, tuple[np.ndarray, dict[str, np.ndarray]]] = {}
        self._keep: tuple[str, ...] = ()
        self._keep_left = 0

    def bind(self, manifest: Mapping[str, Any]) -> None:
        """Accept only files of the campaign described by ``manifest``."""
        self.identity = campaign_identity(_jsonable(manifest))

    # -- manifest
    @property
    def manifest_path(self) -> Path:
        """``DIR/manifest.json``."""
        return self.root / MANIFEST

    def read_manifest(self) -> dict[str, Any] | None:
        """The stored manifest, or ``None``."""
        if not self.manifest_path.is_file():
            return None
        try:
            data = json.loads(self.manifest_path.read_text(encoding="utf-8"))
        except (OSError, ValueError, RecursionError) as exc:
            reason = " ".join(str(exc).split())[:120]
            raise CampaignError(
                f"unreadable manifest {str(self.manifest_path)!r}: {reason}"
            ) from None
        if not isinstance(data, dict):
            raise CampaignError(f"manifest {str(self.manifest_path)!r} is not a JSON object")
        return data

    def require_manifest(self) -> dict[str, Any]:
        """The stored manifest; :class:`CampaignError` when there is none."""
        m = self.read_manifest()
        if m is None:
            raise CampaignError(f"{str(self.root)!r} has no manifest.json: not a campaign folder")
        return m

    def foreign_entries(self) -> list[str]:
        """Campaign files present in a folder that has no manifest (they cannot be trusted)."""
        if self.manifest_path.is_file():
            return []
        return [n for n in CAMPAIGN_ENTRIES if (self.root / n).exists()]

    def write_manifest(self, manifest: Mapping[str, Any]) -> None:
        """Atomically write the manifest."""
        self.root.mkdir(parents=True, exist_ok=True)
        text = json.dumps(_jsonable(manifest), indent=2, sort_keys=True)
        write_text_atomic(self.manifest_path, text + "\n")

    def check_manifest(self, stored: Mapping[str, Any], wanted: Mapping[str, Any]) -> None:
        """Raise :class:`CampaignError` (one line) unless ``stored`` matches ``wanted``."""
        a = {k: stored.get(k) for k in COMPARED_KEYS}
        b = {k: _jsonable(wanted.get(k)) for k in COMPARED_KEYS}
        diff = first_difference(a, b)
        if diff is not None:
            raise CampaignError(
                f"cannot resume {str(self.root)!r}: the manifest differs ({diff}); "
                "rerun with the original options or use a new --out"
            )

    # -- exclusive use
    @contextlib.contextmanager
    def locked(self) -> Iterator[None]:
        """Hold an exclusive lock on ``DIR/.lock`` (one campaign process per folder).

        Raises
        ------
        CampaignError
            Another process holds the folder.
        """
        self.root.mkdir(parents=True, exist_ok=True)
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            yield
            return
        with open(self.root / ".lock", "a+b") as fh:
            try:
                fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                raise CampaignError(
                    f"{str(self.root)!r} is in use by another campaign process"
                ) from None
            try:
                yield
            finally:
                fcntl.flock(fh.fileno(), fcntl.LOCK_UN)

    # -- checkpoints
    def part_path(self, batch: int) -> Path:
        """Parquet part of batch ``batch``."""
        return self.parts / f"part-{batch:05d}.parquet"

    def series_path(self, batch: int) -> Path:
        """netCDF series of batch ``batch``."""
        return self.series / f"batch-{batch:05d}.nc"

    def clean_temporaries(self) -> int:
        """Remove temporaries left by a killed writer (``.NAME.XXXX.tmp``); return how many."""
        n = 0
        for folder in (self.root, self.parts, self.series, self.root / "plots"):
            if folder.is_dir():
                for f in folder.glob(".*.tmp"):
                    if f.is_file() and not f.is_symlink():
                        f.unlink(missing_ok=True)
                        n += 1
        return n

    def done_batches(self) -> set[int]:
        """Batches whose part file exists (not yet verified: see :meth:`audit`)."""
        if not self.parts.is_dir():
            return set()
        out = set()
        for f in self.parts.glob("part-*.parquet"):
            b = _batch_index(f)
            if b is not None:
                out.add(b)
        return out

    def reject(self, path: Path, reason: str) -> Path:
        """Move a file that does not belong to ``DIR/rejected/`` (never deleted); return it."""
        self.rejected.mkdir(parents=True, exist_ok=True)
        stamp = time.strftime("%Y%m%dT%H%M%S")
        dest = self.rejected / f"{stamp}-{path.parent.name}-{path.name}"
        k = 1
        while dest.exists():
            dest = self.rejected / f"{stamp}-{k}-{path.parent.name}-{path.name}"
            k += 1
        os.replace(path, dest)
        log.warning("campaign %s: %s does not belong (%s); moved to %s", self.root, path.name,
                    reason, dest)  # fmt: skip
        return dest

    def verify_part(self, batch: int, runs: range, n_controllers: int, full: bool = True
                    ) -> str | None:  # fmt: skip
        """Why the part of ``batch`` cannot be used (``None``: it belongs and is intact)."""
        import pyarrow.parquet as pq

        path = self.part_path(batch)
        try:
            meta = (pq.read_schema(path).metadata or {}).get(PART_META_KEY)
            if meta is None:
                return "no campaign identity"
            info = json.loads(meta)
        except Exception as exc:  # unreadable, truncated, not Parquet
            return f"unreadable ({type(exc).__name__})"
        why = _check_identity(info, self.identity, batch, runs, len(runs) * n_controllers)
        if why is not None or not full:
            return why
        try:
            import pandas as pd

            table = normalise_table(pd.read_parquet(path))
        except Exception as exc:
            return f"unreadable ({type(exc).__name__})"
        if len(table) != info.get("rows"):
            return f"{len(table)} rows, the file says {info.get('rows')}"
        if sorted(set(table["run"].tolist())) != list(runs):
            return "its rows are not the runs of its batch"
        if table_digest(table) != info.get("checksum"):
            return "checksum mismatch"
        return None

    def verify_series(self, batch: int, runs: range, full: bool = True) -> str | None:
        """Why the series file of ``batch`` cannot be used (``None``: it belongs, intact)."""
        import xarray as xr

        path = self.series_path(batch)
        if not path.is_file():
            return "missing"
        try:
            with xr.open_dataset(path, engine="scipy") as ds:
                attrs = ds.attrs
                info = {
                    "campaign": attrs.get("ghvppc_campaign"),
                    "batch": int(attrs.get("ghvppc_batch", -1)),
                    "runs": [int(x) for x in str(attrs.get("ghvppc_runs", "")).split(":")],
                    "rows": int(ds.sizes.get("run", -1)),
                    "checksum": attrs.get("ghvppc_checksum"),
                }
                why = _check_identity(info, self.identity, batch, runs, len(runs))
                if why is None and [int(r) for r in ds["run"].values] != list(runs):
                    why = "its runs are not the runs of its batch"
                if why is None and full and series_digest(ds.load()) != info["checksum"]:
                    why = "checksum mismatch"
        except Exception as exc:  # unreadable, truncated, not netCDF
            return f"unreadable ({type(exc).__name__})"
        return why

    def audit(self, n_runs: int, batch_size: int, n_controllers: int, series: bool
              ) -> tuple[set[int], list[tuple[Path, str]]]:  # fmt: skip
        """Verify every part (and series) file; move the ones that do not belong aside.

        Returns
        -------
        good : set of int
            Batches whose files belong to this campaign and are intact.
        rejected : list of (Path, str)
            Files moved to ``DIR/rejected/`` and why.
        """
        n_batches = -(-n_runs // batch_size)
        good: set[int] = set()
        rejected: list[tuple[Path, str]] = []
        seen: set[int] = set()
        for folder, pattern in ((self.parts, "*"), (self.series, "*")):
            if not folder.is_dir():
                continue
            for f in sorted(folder.glob(pattern)):
                if f.name.startswith(".") or f.is_dir():
                    continue
                b = _batch_index(f)
                expected = (self.part_path(b) if folder == self.parts else self.series_path(b)
                            ) if b is not None else None  # fmt: skip
                if b is None or expected != f or not 0 <= b < n_batches:
                    rejected.append((self.reject(f, "not a batch of this campaign"), "stray"))
                    continue
                seen.add(b)
        for b in sorted(seen):
            runs = range(b * batch_size, min(n_runs, (b + 1) * batch_size))
            part = self.part_path(b)
            why = self.verify_part(b, runs, n_controllers) if part.is_file() else "missing"
            if why is None and series:
                why = self.verify_series(b, runs)
                if why is not None:
                    why = f"series: {why}"
            if why is None:
                good.add(b)
                continue
            for f in (part, self.series_path(b)):
                if f.is_file():
                    rejected.append((self.reject(f, why), why))
        return good, rejected

    def keep_series(self, variables: Sequence[str], limit_bytes: int) -> None:
        """Keep ``variables`` of the series of every batch written from now on in memory.

        The summary's envelope figure then reads them from :meth:`memory_series`
        instead of opening every series file again (~0.45 s CPU for 1,000 runs, the
        end phase's longest task); above ``limit_bytes`` in all, nothing is kept.
        """
        self._keep = tuple(variables)
        self._keep_left = int(limit_bytes)

    def _remember(self, output: BatchOutput, table: pd.DataFrame) -> None:
        self._tables[output.batch] = table
        if not self._keep or output.series is None:
            return
        order = _run_order(output.runs)  # as batch_dataset
        kept = {v: _reorder(output.series[v], order) for v in self._keep if v in output.series}
        self._keep_left -= sum(a.nbytes for a in kept.values())
        if self._keep_left < 0:  # too large: read the files at the end, as before
            self._keep, self._series = (), {}
            return
        runs = _reorder(np.asarray(output.runs, dtype=np.int64), order)
        self._series[output.batch] = (runs, kept)

    def memory_series(self, batches: Iterable[int], controllers: Sequence[str],
                      time: np.ndarray) -> SeriesArrays | None:  # fmt: skip
        """The kept series of ``batches`` (in order), or ``None``.

        ``None`` unless every batch was written by this object with its series kept
        (a resumed campaign's earlier batches are in files only).  The values are
        those of the files (:func:`open_series`): float32, runs in batch order.  Plain
        arrays (:class:`SeriesArrays`), no xarray Dataset: building one imports
        ``dask.array`` when Dask is installed (~0.9 s CPU at the end of a campaign).
        """
        bs = list(batches)
        if not bs or any(b not in self._series for b in bs):
            return None
        runs = np.concatenate([self._series[b][0] for b in bs])
        names = list(self._series[bs[0]][1])
        data = {v: np.concatenate([self._series[b][1][v] for b in bs], axis=0) for v in names}
        return SeriesArrays(runs, tuple(str(c) for c in controllers),
                            np.asarray(time, dtype=np.float64), data)  # fmt: skip

    def write_batch(self, output: BatchOutput, controllers: Sequence[str],
                    runs: range | None = None) -> None:  # fmt: skip
        """Write a finished batch: series first, then the part (atomic each, with identity)."""
        import pyarrow.parquet as pq

        rr = runs if runs is not None else range(min(output.runs), max(output.runs) + 1)
        series, part, table = _encode(output, controllers, rr, self.identity or "")
        if series is not None:
            write_bytes_atomic(self.series_path(output.batch), series)
        with atomic_path(self.part_path(output.batch)) as tmp:
            pq.write_table(part, tmp)
        self._remember(output, table)

    def read_table(self, controllers: Sequence[str] | None = None,
                   batches: Iterable[int] | None = None) -> pd.DataFrame:  # fmt: skip
        """The parts of ``batches`` (default: every part), concatenated and normalised.

        Without ``batches`` every part must prove it belongs (identity, batch,
        row count, checksum) against the bound manifest (:meth:`bind`).  With
        ``batches``, the rows of a batch this object wrote are the ones it wrote
        (kept in memory; its part holds exactly those), the others are read.
        """
        import pandas as pd

        if batches is not None:
            wanted = sorted(batches)
            if wanted and all(b in self._tables for b in wanted):
                frames = [self._tables[b] for b in wanted]
                return normalise_table(pd.concat(frames, ignore_index=True, sort=False),
                                       controllers)  # fmt: skip
            files = [self.part_path(b) for b in wanted]
        else:
            files = sorted(self.parts.glob("part-*.parquet")) if self.parts.is_dir() else []
            if files and self.identity is not None:
                m = self.read_manifest() or {}
                bs, n = int(m.get("batch_size") or 0), int(m.get("runs") or 0)
                nc = len(m.get("controllers") or [])
                for f in files:
                    b = _batch_index(f)
                    rng = range(b * bs, min(n, (b + 1) * bs)) if b is not None and bs else range(0)
                    why = self.verify_part(b if b is not None else -1, rng, nc)
                    if why is not None:
                        raise CampaignError(f"part {str(f)!r} does not belong: {why}")
        if not files:
            return normalise_table(pd.DataFrame({c: [] for c in LEADING_COLUMNS}), controllers)
        frames = [pd.read_parquet(f) for f in files]
        return normalise_table(pd.concat(frames, ignore_index=True, sort=False), controllers)

    def write_table(self, table: pd.DataFrame) -> Path:
        """Atomically write ``runs.parquet``."""
        path = self.root / "runs.parquet"
        with atomic_path(path) as tmp:
            table.to_parquet(tmp, engine="pyarrow", index=False)
        return path


def encode_batch(output: BatchOutput, controllers: Sequence[str], rr: range,
                 ident: str) -> tuple[bytes | None, pa.Table]:  # fmt: skip
    """A batch's series file (netCDF bytes, ``None`` without series) and Parquet part table."""
    series, part, _ = _encode(output, controllers, rr, ident)
    return series, part


def _encode(output: BatchOutput, controllers: Sequence[str], rr: range,
            ident: str) -> tuple[bytes | None, pa.Table, pd.DataFrame]:  # fmt: skip
    """:func:`encode_batch` and the normalised rows the part holds."""
    import pandas as pd
    import pyarrow as pa

    series = None
    if output.series is not None and output.time is not None:
        series = _series_file(output, controllers, rr, ident)
    table = normalise_table(pd.DataFrame(output.rows), controllers)
    info = {"campaign": ident, "batch": int(output.batch), "runs": [rr.start, rr.stop],
            "rows": len(table), "checksum": table_digest(table)}  # fmt: skip
    arrow = pa.Table.from_pandas(table, preserve_index=False)
    meta = dict(arrow.schema.metadata or {})
    meta[PART_META_KEY] = json.dumps(info).encode()
    return series, arrow.replace_schema_metadata(meta), table


def warm_write_path() -> None:
    """Encode and write (to memory) a one-run batch: the imports and lazy set-up of a write.

    The first :meth:`CampaignStore.write_batch` otherwise spends ~1 s importing and
    initialising pandas, pyarrow's Parquet writer and scipy's netCDF writer;
    :func:`ghvppc.campaign.runner.preload` runs this in a background thread.
    """
    import pyarrow.parquet as pq

    from ghvppc.campaign.worker import BatchOutput

    row = {"run": 0, "controller": "c", "termination": "completed", "termination_time": 1.0,
           "error": "", "finished": True, "in_range": True, "in_bounds": None,
           "success": True, "draw.x": 0.0, "m": 1.0}  # fmt: skip
    out = BatchOutput(0, (0,), [row], {"e_alpha": np.zeros((1, 1, 2), np.float32)},
                      np.array([0.0, 0.1]))  # fmt: skip
    _, part = encode_batch(out, ["c"], range(0, 1), "")
    pq.write_table(part, io.BytesIO())


def _check_identity(info: Mapping[str, Any], identity: str | None, batch: int, runs: range,
                    rows: int) -> str | None:  # fmt: skip
    """Why a file's identity record does not match (``None``: it matches)."""
    if identity is not None and info.get("campaign") != identity:
        return "another campaign's file"
    if info.get("batch") != batch:
        return f"it is batch {info.get('batch')}'s file"
    if list(info.get("runs") or []) != [runs.start, runs.stop]:
        return f"runs {info.get('runs')} instead of [{runs.start}, {runs.stop}]"
    if info.get("rows") != rows:
        return f"{info.get('rows')} rows instead of {rows}"
    return None


def _run_order(runs: Sequence[int]) -> np.ndarray | None:
    """``np.argsort(runs, kind="stable")``, or ``None`` when that is the identity (sorted runs)."""
    r = np.asarray(runs)
    if r.size < 2 or bool(np.all(r[1:] >= r[:-1])):
        return None
    return np.argsort(r, kind="stable")


def _reorder(a: np.ndarray, order: np.ndarray | None) -> np.ndarray:
    """``a[order]`` along the first axis (``a`` itself, not a copy, when ``order`` is None)."""
    return a if order is None else a[order]


def _series_file(output: BatchOutput, controllers: Sequence[str], rr: range,
                 ident: str) -> bytes:  # fmt: skip
    """The series file of a batch: netCDF3 (64-bit offset) bytes, written with scipy directly.

    netCDF3 (scipy): ~15x faster to write than netCDF4/HDF5 for these small files
    (HDF5 metadata dominates) and just as lazily readable; no int64.  The bytes are
    those ``xarray.Dataset.to_netcdf(engine="scipy", format="NETCDF3_64BIT")`` wrote
    for :func:`batch_dataset` with ``run`` as int32 and the identity attributes (the
    same dimensions, variables, attributes and order; tested byte for byte), without
    xarray: building a Dataset imports ``dask.array`` and ``to_netcdf`` imports
    ``distributed`` when they are installed (~1.3 s CPU of a campaign,
    ``docs/campaign.md``, Session 8), and costs ~10 ms per batch besides.
    """
    from scipy.io import netcdf_file

    from ghvppc.campaign.worker import SERIES_VARIABLES

    assert output.series is not None and output.time is not None
    order = _run_order(output.runs)
    runs = _reorder(np.asarray(output.runs, dtype=np.int64), order)
    time = np.asarray(output.time, dtype=np.float64)
    data = {v: _reorder(np.asarray(arr, dtype=np.float32), order)
            for v, arr in output.series.items()}  # fmt: skip
    checksum = _series_checksum(runs, controllers, time, data)
    names = [str(c).encode("utf-8") for c in controllers]
    width = max((len(b) for b in names), default=0)
    strdim = f"string{width}"
    buf = _KeptBytes()
    f = netcdf_file(buf, "w", version=2)  # version 2: the 64-bit offset format
    # global attributes, dimensions and variables in xarray's order
    f.batch = np.int32(output.batch)
    f.ghvppc_campaign = ident
    f.ghvppc_batch = str(int(output.batch))
    f.ghvppc_runs = f"{rr.start}:{rr.stop}"
    f.ghvppc_checksum = checksum
    f.createDimension("run", runs.size)
    f.createDimension("controller", len(names))
    f.createDimension("time", time.size)
    f.createDimension(strdim, width)
    var = f.createVariable("time", "d", ("time",))
    var.units, var.long_name, var._FillValue = "s", "time", np.float64(np.nan)
    var[:] = time
    var = f.createVariable("controller", "c", ("controller", strdim))
    var._Encoding = "utf-8"
    chars = np.array(names, dtype=f"S{max(width, 1)}").view("S1").reshape(len(names), -1)
    var[:] = chars[:, :width]
    for v, arr in data.items():
        var = f.createVariable(v, "f", ("run", "controller", "time"))
        var.units, var.long_name = SERIES_VARIABLES.get(v, "1"), _long_name(v)
        var._FillValue = np.float32(np.nan)
        var[:] = arr  # NaN bit patterns as they are (as xarray writes them)
    var = f.createVariable("run", "i", ("run",))
    var[:] = runs.astype(np.int32)
    f.close()  # writes the file once
    out = buf.getvalue()
    io.BytesIO.close(buf)  # closed: netcdf_file's __del__ does not write it again
    return out


class _KeptBytes(io.BytesIO):
    """A buffer :meth:`scipy.io.netcdf_file.close` writes into but cannot close."""

    def close(self) -> None:
        """Keep the bytes (closed with ``io.BytesIO.close`` once they are read)."""


def batch_dataset(output: BatchOutput, controllers: Sequence[str]) -> xr.Dataset:
    """The series of one batch as a Dataset (dims run, controller, time)."""
    import xarray as xr

    from ghvppc.campaign.worker import SERIES_VARIABLES

    assert output.series is not None and output.time is not None
    order = np.argsort(np.asarray(output.runs), kind="stable")
    runs = np.asarray(output.runs, dtype=np.int64)[order]
    data = {
        v: (("run", "controller", "time"), arr[order],
            {"units": SERIES_VARIABLES.get(v, "1"), "long_name": _long_name(v)})
        for v, arr in output.series.items()
    }  # fmt: skip
    return xr.Dataset(
        data,
        coords={
            "run": ("run", runs),
            "controller": ("controller", np.array(list(controllers), dtype=object)),
            "time": ("time", np.asarray(output.time), {"units": "s", "long_name": "time"}),
        },
        attrs={"batch": int(output.batch)},
    )


def _long_name(v: str) -> str:
    if v.startswith("e_"):
        return f"{v[2:]} tracking error (actual - command)"
    if v.startswith("rho_"):
        side, ch = v.split("_")[1], v.rsplit("_", 1)[1]
        return f"{side} performance bound of the {ch} error"
    return v

"""Configure-then-run entry point for one simulation (plant + controller + commands).

:class:`RunSpec` holds everything a run needs (validated, no simulation in the
constructor); :func:`run` executes it with the compiled loop, or with a
user-written Python controller through the same step sequence.
"""

from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ghvppc.control.diagnostics import N_DIAG
from ghvppc.control.errors import ControllerError
from ghvppc.control.fixed import N_FIXED_PARAMS
from ghvppc.control.registry import LoadedController
from ghvppc.integrate.tableaus import get_tableau
from ghvppc.results.result import Deferred, SimulationResult, step_time
from ghvppc.simulate.loop import (
    N_SUMMARY_DIAG,
    TERMINATION_REASONS,
    controller_loop,
    default_health,
    recorded_qbar,
)
from ghvppc.vehicle.layout import N_STATE
from ghvppc.vehicle.params import PlantParams

#: the loop's records: ``"full"`` (every group: :func:`run`, a result's public arrays)
#: and ``"summary"`` (the groups a campaign's flags, metrics and series read)
RECORDS: tuple[str, ...] = ("full", "summary")
#: the compiled loop's output arrays, in its argument order: ``(name, shape of one
#: sample, dtype, records that keep it)``; the one declaration :class:`LoopBuffers`
#: allocates from and the memory estimates read.  A group a record does not keep is
#: passed with no rows (:func:`ghvppc.simulate.loop.record` skips it)
LOOP_OUTPUTS: tuple[tuple[str, tuple[int, ...], type, tuple[str, ...]], ...] = (
    ("t", (), np.float64, RECORDS),
    ("x", (N_STATE,), np.float64, RECORDS),
    ("cmd", (3,), np.float64, RECORDS),
    ("cmd_dot", (3,), np.float64, ("full",)),
    ("u", (3,), np.float64, ("full",)),
    ("diag", (N_DIAG,), np.float64, ("full",)),
    ("flag", (), np.int64, RECORDS),
    ("mach", (), np.float64, RECORDS),
    ("summary_diag", (N_SUMMARY_DIAG,), np.float64, ("summary",)),
)


def record_sample_bytes(record: str = "full") -> int:
    """Bytes of one sample in the loop's output buffers of ``record`` (:data:`LOOP_OUTPUTS`)."""
    if record not in RECORDS:
        raise ValueError(f"record must be one of {RECORDS}, got {record!r}")
    return sum(np.dtype(d).itemsize * math.prod(s) for _, s, d, r in LOOP_OUTPUTS if record in r)


#: bytes of one sample in the loop's output buffers of the full record (528)
LOOP_SAMPLE_BYTES = record_sample_bytes("full")
#: bytes kept per stored sample: the loop's buffers, the result's trimmed copies of
#: them and its dynamic pressure (evaluated when first read)
SAMPLE_BYTES = 2 * LOOP_SAMPLE_BYTES + 8


class MemoryLimitError(ValueError):
    """A request needs more memory than the machine has available (one-line message)."""


def available_memory() -> int | None:
    """Memory available to new allocations (``MemAvailable`` of ``/proc/meminfo``), bytes."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):  # pragma: no cover - not Linux
        pass
    try:  # pragma: no cover - fallback
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover
        return None


def format_bytes(n: float) -> str:
    """``1.5 GiB``-style size."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024.0 or unit == "PiB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024.0
    return f"{n:.3g} PiB"  # pragma: no cover


def run_memory(n_steps: int, decimation: int = 1) -> int:
    """Estimated memory of one run with ``n_steps`` steps keeping every ``decimation``-th."""
    return int((n_steps // max(1, decimation) + 3) * SAMPLE_BYTES)


def check_memory(needed: int, what: str, hint: str) -> None:
    """Raise :class:`MemoryLimitError` when ``needed`` bytes exceed the available memory."""
    avail = available_memory()
    if avail is not None and needed > avail:
        raise MemoryLimitError(
            f"{what} would need about {format_bytes(needed)} of memory but "
            f"{format_bytes(avail)} is available; {hint}"
        )


@dataclass(frozen=True)
class RunSpec:
    """Everything one run needs.

    Attributes
    ----------
    plant : PlantParams
        The true plant (uncertainties and disturbances included).
    x0 : ndarray (18,)
        Initial state.
    t_final : float
        Final time, s (the run starts at ``t0``).
    cmd_times, cmd_values : ndarray
        Raw command breakpoints: times (n,) and alpha, beta, mu values (n, 3), rad.
    controller : object, optional
        The controller: a :class:`~ghvppc.control.registry.LoadedController` (built-in
        or third-party, compiled or Python) or a compiled controller object
        (:class:`~ghvppc.control.protocol.CompiledController`; its class will do).  A
        compiled one runs in the loop compiled for it
        (:func:`~ghvppc.simulate.loop.controller_loop`) with ``controller_params`` and
        ``controller_state_size``.  Default: fixed zero gains (the surfaces hold zero;
        plant-only runs).
    controller_params : ndarray
        Packed controller parameters ``CP``.
    controller_state_size : int
        Length of the controller state ``CS``.
    model_plant : PlantParams, optional
        The controller's model (default: ``plant.nominal()``).
    dt : float
        Fixed step, s (paper: 0.005).
    integrator : str
        Butcher tableau name (default ``rk4``).
    tau_prefilter : float
        Command prefilter time constant, s (paper: 0.3; 0 disables).
    health : ndarray, optional
        Health/validity limits (:func:`ghvppc.simulate.loop.default_health`).
    decimation : int
        Keep every ``decimation``-th sample.
    python_controller : object, optional
        A user controller following :class:`ghvppc.control.protocol.Controller`
        (takes precedence over ``controller``).
    attrs : dict
        Metadata copied into the result.
    """

    plant: PlantParams
    x0: NDArray[np.float64]
    t_final: float
    cmd_times: NDArray[np.float64]
    cmd_values: NDArray[np.float64]
    controller: Any = None
    controller_params: NDArray[np.float64] = field(default_factory=lambda: np.zeros(N_FIXED_PARAMS))
    controller_state_size: int = 1
    model_plant: PlantParams | None = None
    dt: float = 0.005
    integrator: str = "rk4"
    tau_prefilter: float = 0.3
    t0: float = 0.0
    health: NDArray[np.float64] | None = None
    decimation: int = 1
    is_ppc: bool = False
    python_controller: Any = None
    attrs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and self.dt > 0.0):
            raise ValueError(f"dt must be > 0 s, got {self.dt}")
        if not (math.isfinite(self.t_final) and self.t_final > self.t0):
            raise ValueError(f"t_final must be > t0 = {self.t0} s, got {self.t_final}")
        if self.decimation < 1:
            raise ValueError(f"decimation must be >= 1, got {self.decimation}")
        if np.shape(self.x0) != (N_STATE,):
            raise ValueError(f"x0 must have shape ({N_STATE},), got {np.shape(self.x0)}")
        ct = np.asarray(self.cmd_times)
        cv = np.asarray(self.cmd_values)
        if ct.ndim != 1 or ct.size < 1 or cv.shape != (ct.size, 3):
            raise ValueError("cmd_times must be (n,) and cmd_values (n, 3)")
        if np.any(np.diff(ct) <= 0.0):
            raise ValueError("cmd_times must be strictly increasing")
        if self.tau_prefilter < 0.0:
            raise ValueError(f"tau_prefilter must be >= 0 s, got {self.tau_prefilter}")
        get_tableau(self.integrator)
        steps = (self.t_final - self.t0) / self.dt
        check_memory(
            run_memory(int(min(steps, 2**62)), self.decimation),
            f"a run of {self.t_final - self.t0:g} s at dt = {self.dt:g} s ({steps:.3g} steps, "
            f"every {self.decimation} kept)",
            "raise dt or output_decimation, or shorten duration",
        )

    #: the fields a run or its caller may modify: every :meth:`owned_copy` has its own
    _OWNED = ("x0", "cmd_times", "cmd_values", "controller_params", "health", "attrs")

    def owned_copy(self, **shared: Any) -> RunSpec:
        """This spec, with its arrays and ``attrs`` copied and ``shared`` fields replaced.

        The constructor's checks are not run again (``dataclasses.replace`` would, a
        ``/proc/meminfo`` read included): the copy is for fields they do not depend
        on.  Everything not listed in ``_OWNED`` or ``shared`` (frozen configs, the
        controller) is shared with this spec.
        """
        new = copy.copy(self)
        for name in self._OWNED:
            value = getattr(self, name)
            if isinstance(value, np.ndarray):
                value = value.copy()
            elif isinstance(value, dict):
                value = dict(value)
            object.__setattr__(new, name, value)  # frozen: set once, on the new copy
        for name, value in shared.items():
            object.__setattr__(new, name, value)
        return new

    def with_plant(self, plant: PlantParams) -> RunSpec:
        """This run with another true plant (a dispersed draw of the same scenario).

        Everything the constructor checks (timing, commands, the initial state's
        shape, the integrator, the memory of a run) is independent of the true
        plant, so it is not checked again (:meth:`owned_copy`); the plant must be a
        validated :class:`~ghvppc.vehicle.params.PlantParams`.

        Raises
        ------
        TypeError
            ``plant`` is not a ``PlantParams``.
        """
        if not isinstance(plant, PlantParams):
            raise TypeError(f"plant must be a PlantParams, got {type(plant).__name__}")
        return self.owned_copy(plant=plant)

    @property
    def n_steps(self) -> int:
        """Number of fixed steps from ``t0`` to ``t_final``."""
        return int(round((self.t_final - self.t0) / self.dt))


def _view(a: NDArray[Any], n: int) -> NDArray[Any]:
    return a[: int(n)]


def _trimmed(a: NDArray[Any], n: int) -> NDArray[Any]:
    return a[: int(n)].copy()


def compiled_kernels(controller: Any) -> Any:
    """The object holding the compiled ``reset``/``step`` of ``controller`` (None: fixed
    zero gains), or None when it is a Python controller (the per-step loop runs it)."""
    if controller is None:
        from ghvppc.control.builtin.fixed import FixedGain

        return FixedGain
    if isinstance(controller, LoadedController):
        return controller.obj if controller.compiled else None
    return controller


def python_part(spec: RunSpec) -> Any:
    """The Python controller ``spec`` runs (None when it runs compiled)."""
    if spec.python_controller is not None:
        return spec.python_controller
    ctl = spec.controller
    if isinstance(ctl, LoadedController) and not ctl.compiled:
        return ctl.obj
    return None


def compiled_loop(controller: Any) -> Any:
    """:func:`~ghvppc.simulate.loop.controller_loop` of ``controller`` (a spec's), with a
    third-party kernel numba cannot type reported as one line (:class:`ControllerError`)."""
    from numba.core.errors import TypingError

    kernels = compiled_kernels(controller)
    loop = controller_loop(kernels)
    name = getattr(controller, "name", None) or getattr(kernels, "name", "controller")

    def run_compiled(*args: Any) -> Any:
        try:
            return loop(*args)
        except TypingError as exc:
            lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
            why = next((ln for ln in lines if not ln.startswith("Failed in")), "typing error")
            raise ControllerError(
                f"controller {name!r}: its reset/step do not compile in the loop "
                f"(signatures in docs/extending.md): {why[:200]}"
            ) from None

    return run_compiled


@dataclass
class LoopBuffers:
    """The compiled loop's output arrays, room for ``capacity`` samples.

    :func:`run` allocates them per run; a campaign worker keeps one set and
    reuses it run after run (:func:`run_into`), which saves the allocation and
    the first-touch page faults of ~10 MB per 100 s run.  The groups a record does
    not keep have no rows (:data:`LOOP_OUTPUTS`) and are not recorded.
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    cmd: NDArray[np.float64]
    cmd_dot: NDArray[np.float64]
    u: NDArray[np.float64]
    diag: NDArray[np.float64]
    flag: NDArray[np.int64]
    mach: NDArray[np.float64]
    summary_diag: NDArray[np.float64]

    @classmethod
    def allocate(cls, capacity: int, runs: int | None = None, record: str = "full") -> LoopBuffers:
        """Uninitialised buffers for ``capacity`` samples (the loop writes every row it keeps).

        ``runs``: a stack of that many runs (a leading axis, as the prange executor
        passes them to its parallel loop); :meth:`run` is one run's view.  ``record``:
        ``"full"`` or ``"summary"`` (:data:`RECORDS`); the groups it does not keep get
        no rows.
        """
        record_sample_bytes(record)  # checks the name
        lead = () if runs is None else (int(runs),)
        arrays = (
            np.empty((*lead, int(capacity) if record in keep else 0, *shape), dtype=d)
            for _, shape, d, keep in LOOP_OUTPUTS
        )
        return cls(*arrays)

    @property
    def capacity(self) -> int:
        """Samples the buffers hold (per run)."""
        return int(self.t.shape[-1])

    @property
    def record(self) -> str:
        """``"summary"`` when the summary record's own group has rows, else ``"full"``."""
        return "summary" if self.summary_diag.shape[-2] > 0 else "full"

    def arrays(self) -> tuple[NDArray[Any], ...]:
        """The loop's output arguments, in order (:data:`LOOP_OUTPUTS`)."""
        return tuple(getattr(self, entry[0]) for entry in LOOP_OUTPUTS)

    def run(self, i: int) -> LoopBuffers:
        """Run ``i`` of stacked buffers (views)."""
        return LoopBuffers(*(a[i] for a in self.arrays()))

    def first(self, k: int) -> LoopBuffers:
        """Runs ``[0, k)`` of stacked buffers (views)."""
        return LoopBuffers(*(a[:k] for a in self.arrays()))


def samples_needed(spec: RunSpec) -> int:
    """Rows the loop may write for ``spec`` (``n_steps // decimation + 3``)."""
    return spec.n_steps // spec.decimation + 3


def run_into(spec: RunSpec, out: LoopBuffers) -> tuple[int, int, float]:
    """Execute ``spec`` into ``out`` (at least :func:`samples_needed` rows).

    Returns ``(n_saved, termination_code, last_time)``; rows ``[0, n_saved)`` of
    ``out`` hold the run.  The code path of :func:`run`, the same numbers.
    """
    need = samples_needed(spec)
    if out.capacity < need:
        raise ValueError(f"buffers hold {out.capacity} samples, the run needs {need}")
    for a in out.arrays():  # a group the loop records must hold the run: no bounds checks
        if 0 < a.shape[0] < need:
            raise ValueError(f"a loop buffer holds {a.shape[0]} samples, the run needs {need}")
    tab = get_tableau(spec.integrator)
    P = spec.plant.pack()
    D = spec.plant.disturbance_table()
    MP = (spec.model_plant or spec.plant.nominal()).pack()
    H = spec.health if spec.health is not None else default_health()
    n = spec.n_steps
    x0 = np.ascontiguousarray(spec.x0, dtype=np.float64)
    ct = np.ascontiguousarray(spec.cmd_times, dtype=np.float64)
    cv = np.ascontiguousarray(spec.cmd_values, dtype=np.float64)
    python_controller = python_part(spec)
    if python_controller is not None:
        from ghvppc.simulate.python_loop import run_python_controller

        saved, code, t_end = run_python_controller(
            x0, spec.t0, spec.dt, n, P, D, tab, ct, cv, spec.tau_prefilter,
            python_controller, H, spec.decimation,
            *out.arrays(),
        )  # fmt: skip
    else:
        CS = np.zeros(max(int(spec.controller_state_size), 1))
        CP = np.ascontiguousarray(spec.controller_params, dtype=np.float64)
        args = (
            x0, spec.t0, spec.dt, n, P, D, tab.A, tab.b, tab.c, ct, cv, spec.tau_prefilter,
            CP, CS, MP, H, spec.decimation,
            *out.arrays(),
        )  # fmt: skip
        saved, code, t_end = compiled_loop(spec.controller)(*args)
    return int(saved), int(code), float(t_end)


def result_from(
    spec: RunSpec,
    out: LoopBuffers,
    saved: int,
    code: int,
    t_end: float,
    *,
    views: bool | None = None,
    air_data: bool = True,
) -> SimulationResult:
    """The :class:`SimulationResult` of rows ``[0, saved)`` of ``out``.

    ``views=None`` (what :func:`run` does): views of the buffers when the run
    filled most of them, trimmed copies when it stopped early (to free the rest);
    ``views=True``: always views (a campaign's reused buffers: valid until the next
    run).  ``air_data=False`` leaves ``mach`` and ``qbar`` empty (for callers that
    read neither).  The dynamic pressure is not recorded by the loop: ``qbar`` is
    evaluated from the result's states when first read
    (:func:`~ghvppc.simulate.loop.recorded_qbar`, the values the loop recorded before:
    a nominal US76 with its ``pow`` per sample, ~0.5 ms for a 100 s run, which a
    caller that never reads it -- a campaign -- does not pay).

    Buffers of the summary record (``out.record == "summary"``) give a result for
    consumers that read only what that record keeps (the campaign's flags, metrics
    and series): ``cmd_dot`` and ``u`` empty, ``diag`` the
    :data:`~ghvppc.simulate.loop.SUMMARY_DIAG` columns
    (:func:`~ghvppc.simulate.loop.diag_offsets` finds them).
    """
    k_end = int(round((float(t_end) - spec.t0) / spec.dt))
    if views is None:
        views = 2 * int(saved) >= out.capacity
    # a completed run fills all but one or two rows, so the result keeps views of
    # them (a copy of ~10 MB per 100 s run cost more than its page faults); a run
    # that stopped early is copied to free the rest
    keep = _view if views else _trimmed
    x = keep(out.x, saved)
    if air_data:
        mach = keep(out.mach, saved)
        qbar: Any = Deferred(recorded_qbar, x)  # evaluated when first read
    else:
        mach = qbar = np.empty(0)
    return SimulationResult(
        t=keep(out.t, saved),
        x=x,
        cmd=keep(out.cmd, saved),
        cmd_dot=keep(out.cmd_dot, saved),
        u=keep(out.u, saved),
        diag=keep(out.summary_diag if out.record == "summary" else out.diag, saved),
        flags=keep(out.flag, saved),
        mach=mach,
        qbar=qbar,
        termination=TERMINATION_REASONS[int(code)],
        termination_time=step_time(spec.t0, spec.dt, k_end),
        termination_step=k_end,
        dt=spec.dt,
        is_ppc=spec.is_ppc,
        attrs=dict(spec.attrs),
    )


def run(spec: RunSpec) -> SimulationResult:
    """Execute a :class:`RunSpec` and return its :class:`SimulationResult`."""
    out = LoopBuffers.allocate(samples_needed(spec))
    saved, code, t_end = run_into(spec, out)
    return result_from(spec, out, saved, code, t_end)

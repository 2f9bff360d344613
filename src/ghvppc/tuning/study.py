"""Seeded, resumable tuning of one controller on one or more scenarios with Optuna.

:func:`tune` runs (or continues) an Optuna study in which every trial is one
simulation per scenario of a point of the controller's declared search space
(:func:`ghvppc.scenarios.controllers.search_space`) and is scored by an
objective of :mod:`ghvppc.tuning.objectives`.  The study is ordinary Optuna
storage (SQLite ``DIR/study.db`` by default, or any RDB URL).

Determinism: the TPE sampler is re-created before every trial with a seed
derived from ``(seed, number of finished trials, worker)``; the suggestions
depend only on that seed and on the finished trials in the storage.  With one
worker the same seed therefore gives the same trials, and a study continued
with ``resume=True`` gives the same trials as one run to the same total in one
go.  With several workers the order in which trials finish depends on timing,
so parallel studies are not reproducible (the evaluation of a given point is).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import signal
import sys
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ghvppc.control.search import SearchDim, overrides_from
from ghvppc.scenarios.config import Scenario
from ghvppc.tuning.objectives import DEFAULT_OBJECTIVE, OBJECTIVES, RunScore, score_run

__all__ = [
    "N_STARTUP_TRIALS",
    "TuneError",
    "TuneResult",
    "TuneSpec",
    "evaluate_point",
    "tune",
]

log = logging.getLogger(__name__)

#: random (seeded) trials before TPE starts modelling
N_STARTUP_TRIALS = 10
#: SQLite busy timeout for several processes on one file, s
SQLITE_TIMEOUT = 120.0
STUDY_FILE = "study.db"

ProgressFn = Callable[[int, int, float], None]


class TuneError(ValueError):
    """Bad tuning input (one line; the CLI exits with code 2)."""


@dataclass(frozen=True)
class TuneSpec:
    """What a study tunes.

    Attributes
    ----------
    scenarios : tuple of Scenario
        Single-run scenarios (no shock sweep); the objective is summed over them.
    controller : str
        Controller name.
    objective : str
        Objective name (:data:`ghvppc.tuning.objectives.OBJECTIVES`).
    seed : int
        Sampler seed.
    """

    scenarios: tuple[Scenario, ...]
    controller: str
    objective: str = DEFAULT_OBJECTIVE
    seed: int = 0

    def __post_init__(self) -> None:
        from ghvppc.scenarios.controllers import search_space

        if not self.scenarios:
            raise TuneError("at least one scenario is needed")
        if self.objective not in OBJECTIVES:
            from ghvppc._validation import closest

            raise TuneError(
                f"--objective: unknown {self.objective!r}{closest(self.objective, OBJECTIVES)} "
                f"(available: {', '.join(OBJECTIVES)})"
            )
        if not 0 <= self.seed <= 2**32 - 1:
            raise TuneError(f"--seed must be in [0, 2**32 - 1], got {self.seed}")
        for sc in self.scenarios:
            if sc.shock is not None:
                raise TuneError(
                    f"scenario {sc.name!r} is a shock sweep (one run per amplitude); "
                    "tune a single-run scenario"
                )
            if self.objective != "itae" and not sc.commands.steps():
                raise TuneError(
                    f"objective {self.objective!r} needs a command step and scenario "
                    f"{sc.name!r} has none; use --objective itae"
                )
        search_space(self.controller)  # raises ControllerError for an unknown name

    @property
    def space(self) -> tuple[SearchDim, ...]:
        """The controller's search space."""
        from ghvppc.scenarios.controllers import search_space

        return tuple(search_space(self.controller))

    @property
    def study_name(self) -> str:
        """Name of the study in its storage."""
        names = "+".join(sc.name for sc in self.scenarios)
        return f"{names}:{self.controller}:{self.objective}:seed{self.seed}"

    def fingerprint(self) -> str:
        """Hash of everything that determines a trial's value (stored with the study)."""
        doc = {
            "scenarios": [sc.model_dump(mode="json") for sc in self.scenarios],
            "controller": self.controller,
            "objective": self.objective,
            "seed": self.seed,
            "space": [d.__dict__ for d in self.space],
            "startup": N_STARTUP_TRIALS,
        }
        text = json.dumps(doc, sort_keys=True, allow_nan=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class TuneResult:
    """Outcome of :func:`tune`.

    Attributes
    ----------
    study_name, storage : str
        Where the study lives (``optuna.load_study(study_name=..., storage=...)``).
    n_trials : int
        Finished trials in the study.
    best_number : int
        Number of the best trial.
    best_value : float
        Its objective.
    best_params : dict
        ``{dimension name: value}``.
    best_overrides : dict
        The same as nested controller parameter overrides.
    best_terms : dict
        The objective's terms and metrics of the best trial.
    new_trials : int
        Trials computed by this call.
    elapsed : float
        Wall time, s.
    files : dict
        Written files by role (``study``, ``best_toml``, ``best_json``, ``trials``,
        ``history``).
    """

    study_name: str
    storage: str
    n_trials: int
    best_number: int
    best_value: float
    best_params: dict[str, float]
    best_overrides: dict[str, Any]
    best_terms: dict[str, Any]
    new_trials: int
    elapsed: float
    files: dict[str, Path] = field(default_factory=dict)


# --------------------------------------------------------------------------- evaluation
def evaluate_point(spec: TuneSpec, values: Mapping[str, float]) -> tuple[float, dict[str, Any]]:
    """Simulate the controller at one point of its space on every scenario of ``spec``.

    Returns
    -------
    value : float
        The objective summed over the scenarios.
    terms : dict
        The terms of every scenario (prefixed ``<scenario>/`` when there are several).
    """
    from ghvppc.scenarios.loader import tuned_scenario
    from ghvppc.simulate.api import build_run_spec
    from ghvppc.simulate.engine import run

    over = overrides_from(spec.space, values)
    total = 0.0
    terms: dict[str, Any] = {}
    for sc in spec.scenarios:
        tsc = tuned_scenario(sc, {spec.controller: over}, controllers=[spec.controller])
        rspec = build_run_spec(tsc, spec.controller)
        result = run(rspec)  # not run_spec: a diverging trial is expected, not a warning
        info = json.loads(rspec.attrs["scenario_info"])
        score: RunScore = score_run(result.to_xarray(), info, spec.objective)
        total += score.value
        prefix = f"{sc.name}/" if len(spec.scenarios) > 1 else ""
        terms.update({f"{prefix}{k}": v for k, v in score.terms.items()})
        terms[f"{prefix}value"] = score.value
    return total, terms


# --------------------------------------------------------------------------- storage
def _optuna() -> Any:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    return optuna


def default_storage(out: Path) -> str:
    """``sqlite:///<out>/study.db`` (absolute path)."""
    return f"sqlite:///{(Path(out) / STUDY_FILE).resolve()}"


def _storage(url: str) -> Any:
    optuna = _optuna()
    kwargs: dict[str, Any] = {}
    if url.startswith("sqlite"):
        kwargs = {"connect_args": {"timeout": SQLITE_TIMEOUT}}
    return optuna.storages.RDBStorage(url, engine_kwargs=kwargs)


def _sampler(seed: int, n_done: int, worker: int) -> Any:
    optuna = _optuna()
    s = int(np.random.SeedSequence([seed, n_done, worker]).generate_state(1)[0])
    return optuna.samplers.TPESampler(
        seed=s, n_startup_trials=N_STARTUP_TRIALS, multivariate=True, constant_liar=True
    )


def _distributions(space: Sequence[SearchDim]) -> dict[str, Any]:
    optuna = _optuna()
    return {d.name: optuna.distributions.FloatDistribution(d.low, d.high, log=d.log) for d in space}


def _finished(study: Any) -> list[Any]:
    optuna = _optuna()
    return list(study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)))


def _study_exists(url: str, name: str) -> bool:
    optuna = _optuna()
    try:
        names = optuna.study.get_all_study_names(storage=_storage(url))
    except Exception as exc:  # noqa: BLE001 - any storage problem is an input problem here
        raise TuneError(f"--storage {url!r} cannot be opened: {str(exc).splitlines()[0]}") from None
    return name in names


def open_study(spec: TuneSpec, url: str, resume: bool) -> Any:
    """Create the study (``resume=False``) or load and check it (``resume=True``)."""
    optuna = _optuna()
    exists = _study_exists(url, spec.study_name)
    if exists and not resume:
        raise TuneError(
            f"study {spec.study_name!r} already exists in {url}; add --resume to continue it "
            "or choose another --out"
        )
    if not exists and resume:
        raise TuneError(f"--resume: no study {spec.study_name!r} in {url}")
    storage = _storage(url)
    if exists:
        study = optuna.load_study(study_name=spec.study_name, storage=storage)
        got = study.user_attrs.get("fingerprint")
        if got != spec.fingerprint():
            raise TuneError(
                f"--resume: study {spec.study_name!r} was made with other inputs (scenario, "
                "--set values, search space or objective differ); use a new --out"
            )
        return study
    study = optuna.create_study(
        storage=storage, study_name=spec.study_name, direction="minimize",
        sampler=_sampler(spec.seed, 0, 0),
    )  # fmt: skip
    study.set_user_attr("fingerprint", spec.fingerprint())
    study.set_user_attr("controller", spec.controller)
    study.set_user_attr("scenarios", [sc.name for sc in spec.scenarios])
    study.set_user_attr("objective", spec.objective)
    study.set_user_attr("seed", spec.seed)
    study.set_user_attr("space", [dict(d.__dict__) for d in spec.space])
    return study


# --------------------------------------------------------------------------- trials
class _Mirror:
    """An in-memory copy of the storage's finished trials, where the sampler proposes.

    Asking in memory and storing each evaluated trial with one ``add_trial`` keeps
    the storage traffic to one transaction per trial (SQLite commits cost ~15 ms
    each here) and leaves no RUNNING trial behind when a run is interrupted.
    """

    def __init__(self, spec: TuneSpec, study: Any) -> None:
        optuna = _optuna()
        self.spec = spec
        self.study = study
        self.memory = optuna.create_study(direction="minimize")
        self.seen: set[int] = set()

    def sync(self) -> int:
        """Copy the storage's new finished trials; return how many are finished."""
        fin = _finished(self.study)
        new = [t for t in fin if t._trial_id not in self.seen]
        if new:
            self.memory.add_trials(new)
            self.seen.update(t._trial_id for t in new)
        return len(fin)


def _run_trials(
    spec: TuneSpec, url: str, n: int, worker: int, progress: ProgressFn | None = None,
    total: int = 0,
) -> None:  # fmt: skip
    optuna = _optuna()
    study = optuna.load_study(study_name=spec.study_name, storage=_storage(url))
    mirror = _Mirror(spec, study)
    dists = _distributions(spec.space)
    for _ in range(n):
        done = mirror.sync()
        mirror.memory.sampler = _sampler(spec.seed, done, worker)
        trial = mirror.memory.ask(dists)
        params = dict(trial.params)
        value, terms = evaluate_point(spec, params)
        mirror.memory.tell(trial, state=optuna.trial.TrialState.FAIL)  # the storage has it
        study.add_trial(
            optuna.trial.create_trial(
                params=params, distributions=dists, value=value,
                user_attrs={"terms": terms, "worker": worker},
            )
        )  # fmt: skip
        if progress is not None:
            progress(done + 1, total, float(study.best_value))


def _die_with_parent() -> None:
    """Linux: the worker gets SIGTERM when its parent dies (no orphaned workers)."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(Exception):
            import ctypes

            libc = ctypes.CDLL("libc.so.6", use_errno=True)
            libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


def _worker_main(spec: TuneSpec, url: str, n: int, worker: int) -> None:
    _die_with_parent()
    _run_trials(spec, url, n, worker)


def _parallel(spec: TuneSpec, url: str, remaining: int, workers: int, study: Any,
              progress: ProgressFn | None, total: int) -> None:  # fmt: skip
    from ghvppc.reproduce.pool import pool_context

    ctx = pool_context()
    shares = [remaining // workers + (1 if i < remaining % workers else 0) for i in range(workers)]
    procs = [
        ctx.Process(target=_worker_main, args=(spec, url, k, i), daemon=True)
        for i, k in enumerate(shares)
        if k > 0
    ]
    for p in procs:
        p.start()
    try:
        while any(p.is_alive() for p in procs):
            for p in procs:
                p.join(timeout=1.0)
            if progress is not None:
                fin = _finished(study)
                if fin:
                    progress(len(fin), total, min(t.value for t in fin))
    finally:
        for p in procs:
            if p.is_alive():
                p.terminate()
                p.join()
    bad = [p.exitcode for p in procs if p.exitcode != 0]
    if bad:
        raise RuntimeError(f"{len(bad)} tuning worker(s) failed (exit codes {bad})")


# --------------------------------------------------------------------------- outputs
def _check_writable(out: Path) -> None:
    from ghvppc.results.staging import OutputError, check_output_dir

    try:
        check_output_dir(out)  # the rules of every --out (no line break, not under a file...)
    except OutputError as exc:
        raise TuneError(str(exc)) from None
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".ghvppc-write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise TuneError(f"--out {str(out)!r} is not writable: {exc.strerror}") from None


def trials_frame(study: Any) -> Any:
    """One row per trial: number, state, value, parameters, objective terms, times."""
    import pandas as pd

    rows = []
    for tr in study.get_trials(deepcopy=False):
        row: dict[str, Any] = {
            "number": tr.number,
            "state": tr.state.name,
            "value": tr.value,
            "duration_s": tr.duration.total_seconds() if tr.duration is not None else None,
        }
        row.update({f"param.{k}": v for k, v in tr.params.items()})
        terms = tr.user_attrs.get("terms", {})
        row.update({f"attr.{k}": v for k, v in terms.items()})
        row["worker"] = tr.user_attrs.get("worker")
        rows.append(row)
    return pd.DataFrame(rows)


def _write_outputs(spec: TuneSpec, study: Any, out: Path, command: str) -> dict[str, Any]:
    from ghvppc.results.io import write_atomic, write_text_atomic
    from ghvppc.scenarios.loader import tuned_scenario
    from ghvppc.tuning.overrides import scenario_toml
    from ghvppc.tuning.plots import history_figure

    best = study.best_trial
    over = overrides_from(spec.space, best.params)
    sc = spec.scenarios[0]
    header = (
        f"{sc.name} with the {spec.controller} parameters of trial {best.number} of study "
        f"{spec.study_name}\n(objective {spec.objective} = {best.value:.6g}); made by:\n"
        f"  {command}\nrun it with: ghvppc run --config <this file>"
    )
    tsc = tuned_scenario(
        sc, {spec.controller: over}, controllers=[spec.controller],
        description=f"{sc.description[:150]} [tuned {spec.controller}]",
    )  # fmt: skip
    files: dict[str, Path] = {}
    files["best_toml"] = write_text_atomic(out / "best.toml", scenario_toml(tsc, header))
    doc = {
        "study_name": spec.study_name,
        "scenarios": [s.name for s in spec.scenarios],
        "controller": spec.controller,
        "objective": spec.objective,
        "seed": spec.seed,
        "command": command,
        "trial": best.number,
        "value": best.value,
        "params": dict(best.params),
        "overrides": over,
        "terms": dict(best.user_attrs.get("terms", {})),
        "n_trials": len(_finished(study)),
    }
    files["best_json"] = write_text_atomic(
        out / "best.json", json.dumps(doc, indent=1, allow_nan=False, default=str) + "\n"
    )
    frame = trials_frame(study)
    files["trials"] = write_atomic(out / "trials.parquet", lambda p: frame.to_parquet(p))
    files["history"] = history_figure(frame, out / "history.png", title=spec.study_name)
    return files


def tune(
    spec: TuneSpec,
    trials: int,
    out: str | Path,
    *,
    workers: int = 1,
    resume: bool = False,
    storage: str | None = None,
    progress: ProgressFn | None = None,
    command: str = "",
) -> TuneResult:
    """Run a study to ``trials`` finished trials and write its outputs into ``out``.

    Parameters
    ----------
    spec : TuneSpec
        Scenarios, controller, objective and seed.
    trials : int
        Total number of finished trials wanted (a resumed study runs only the rest).
    out : str or Path
        Output folder: ``study.db`` (unless ``storage``), ``best.toml`` (a scenario
        file with the best parameters, for ``ghvppc run --config``), ``best.json``,
        ``trials.parquet``, ``history.png``.
    workers : int
        Processes sharing the storage (``> 1``: not reproducible, see module doc).
    resume : bool
        Continue an existing study (checked to have been made with the same inputs).
    storage : str, optional
        Optuna RDB URL instead of ``sqlite:///<out>/study.db``.
    progress : callable, optional
        ``progress(finished, total, best value)`` after trials.
    command : str
        The command line, recorded in ``best.json`` and ``best.toml``.

    Raises
    ------
    TuneError
        Bad input (before anything is written).
    """
    import time

    if trials < 1:
        raise TuneError(f"--trials must be >= 1, got {trials}")
    if not 1 <= workers <= 64:
        raise TuneError(f"--workers must be in [1, 64], got {workers}")
    out = Path(out)
    url = storage if storage is not None else default_storage(out)
    if storage is None and not resume and (out / STUDY_FILE).exists():
        raise TuneError(
            f"{out / STUDY_FILE} already exists; add --resume to continue it "
            "or choose another --out"
        )
    if storage is None and resume and not (out / STUDY_FILE).exists():
        raise TuneError(f"--resume: {out / STUDY_FILE} does not exist")
    if storage is not None:
        _study_exists(url, spec.study_name)  # a bad URL fails here, before --out is made
    _check_writable(out)
    t0 = time.perf_counter()
    study = open_study(spec, url, resume)
    done0 = len(_finished(study))
    remaining = max(0, trials - done0)
    if remaining and workers == 1:
        _run_trials(spec, url, remaining, 0, progress, trials)
    elif remaining:
        _parallel(spec, url, remaining, workers, study, progress, trials)
    fin = _finished(study)
    files = {"study": out / STUDY_FILE} if storage is None else {}
    files.update(_write_outputs(spec, study, out, command))
    best = study.best_trial
    return TuneResult(
        study_name=spec.study_name,
        storage=url,
        n_trials=len(fin),
        best_number=best.number,
        best_value=float(best.value),
        best_params={k: float(v) for k, v in best.params.items()},
        best_overrides=overrides_from(spec.space, best.params),
        best_terms=dict(best.user_attrs.get("terms", {})),
        new_trials=len(fin) - done0,
        elapsed=time.perf_counter() - t0,
        files=files,
    )

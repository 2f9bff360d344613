"""Progress and log output of the command line: a rich bar on a terminal, plain lines otherwise.

On a terminal (stderr is a tty) log records go through :class:`rich.logging.RichHandler`
on the same console as the live progress bar, so warnings print *above* the bar
instead of over it.  When stderr is not a terminal (piped, ``nohup``, CI logs)
there is no live display: every record is one plain line
``YYYY-MM-DD HH:MM:SS LEVEL message``, and :class:`Reporter` logs the progress of
a stage at most once every :data:`PLAIN_EVERY` seconds, plus one line at each
stage change (start and end of the runs, of the figures, of the report).

Levels: progress and stage lines are ``INFO`` (shown by default); ``-v/--verbose``
adds ``DEBUG`` detail (every finished run with its wall time, every figure file).
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable
from types import TracebackType
from typing import Any

from rich.console import Console, ConsoleDimensions

__all__ = [
    "PLAIN_EVERY",
    "PLAIN_WIDTH",
    "Reporter",
    "configure_logging",
    "plural",
    "reset_logging",
]

log = logging.getLogger("ghvppc.progress")

#: minimum spacing of the plain (non-terminal) progress lines of one stage, s
PLAIN_EVERY = 5.0
#: with nothing finished for this long, a plain line says the stage is still running, s
HEARTBEAT = 30.0
#: console width used when the output is not a terminal (tables are never truncated)
PLAIN_WIDTH = 10_000
_PLAIN_FORMAT = "%(asctime)s %(levelname)s %(message)s"
_DATE_FORMAT = "%Y-%m-%d %H:%M:%S"
_NOISY = ("fontTools", "matplotlib", "numba", "h5py", "PIL", "asyncio", "distributed")


def plural(n: int, word: str, many: str | None = None) -> str:
    """``"1 run"``, ``"2 runs"``, ``"1,000 runs"`` (``many`` for irregular plurals)."""
    return f"{n:,} {word if n == 1 else (many or word + 's')}"


class _Console(Console):
    """A console that, when its file is not a terminal, is :data:`PLAIN_WIDTH` wide.

    The file is looked up at each use (``sys.stdout``/``sys.stderr`` as they are
    then), so a module-level console follows redirections.
    """

    @property  # type: ignore[override]
    def size(self) -> ConsoleDimensions:
        if not self.is_terminal:  # ignores COLUMNS too: a pipe has no width
            return ConsoleDimensions(PLAIN_WIDTH, 25)
        return Console.size.fget(self)  # type: ignore[attr-defined,no-any-return]

    @size.setter
    def size(self, new_size: tuple[int, int]) -> None:
        Console.size.fset(self, new_size)  # type: ignore[attr-defined]


class _PlainFormatter(logging.Formatter):
    def __init__(self) -> None:
        super().__init__(_PLAIN_FORMAT, _DATE_FORMAT)


def configure_logging(console: Console, verbose: bool = False) -> logging.Handler:
    """Route ``logging`` (and :mod:`warnings`) of the ``ghvppc`` loggers to ``console``.

    Terminal: a :class:`rich.logging.RichHandler` on ``console`` (records print above
    a live progress bar).  Otherwise a plain, timestamped stream handler.  The
    ``ghvppc`` loggers log at ``INFO`` (``DEBUG`` with ``verbose``); third-party
    loggers at ``WARNING``.  Calling it again replaces the handler it installed.
    """
    root = logging.getLogger()
    for h in list(root.handlers):
        if getattr(h, "_ghvppc_cli", False):
            root.removeHandler(h)
    handler: logging.Handler
    if console.is_terminal:
        from rich.logging import RichHandler

        handler = RichHandler(
            console=console, show_path=False, show_time=True, markup=False, rich_tracebacks=False
        )
        handler.setFormatter(logging.Formatter("%(message)s"))
    else:
        handler = logging.StreamHandler(console.file)
        handler.setFormatter(_PlainFormatter())
    setattr(handler, "_ghvppc_cli", True)  # noqa: B010 (marks the handler this function owns)
    root.addHandler(handler)
    root.setLevel(logging.WARNING)
    logging.getLogger("ghvppc").setLevel(logging.DEBUG if verbose else logging.INFO)
    # a library's logging.config.dictConfig (dask's, on import) disables existing loggers
    for name, lg in list(logging.root.manager.loggerDict.items()):
        if name.startswith("ghvppc") and isinstance(lg, logging.Logger):
            lg.disabled = False
    for noisy in _NOISY:
        logging.getLogger(noisy).setLevel(logging.WARNING)
    logging.captureWarnings(True)
    return handler


def reset_logging() -> None:
    """Remove what :func:`configure_logging` installed (the CLI's ``main`` does at exit)."""
    root = logging.getLogger()
    for h in list(root.handlers):
        if getattr(h, "_ghvppc_cli", False):
            root.removeHandler(h)
            h.close()
    logging.captureWarnings(False)


def _hms(seconds: float) -> str:
    s = max(int(round(seconds)), 0)
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


class Reporter:
    """Progress of a command through its stages.

    Parameters
    ----------
    console : Console
        Where the bar goes (stderr).  A terminal console gets a rich live bar; any
        other gets plain log lines at most every ``every`` seconds per stage.
    every : float, optional
        Spacing of the plain lines (default :data:`PLAIN_EVERY`, or the
        ``GHVPPC_PROGRESS_EVERY`` environment variable).
    clock : callable, optional
        Monotonic clock (tests pass a fake one).
    interactive : bool, optional
        Force the bar (True) or the plain lines (False); default: ``console.is_terminal``.
    heartbeat : bool
        In plain mode, a background thread calls :meth:`beat` every few seconds.
    """

    def __init__(
        self,
        console: Console,
        every: float | None = None,
        clock: Callable[[], float] = time.monotonic,
        interactive: bool | None = None,
        heartbeat: bool = True,
    ) -> None:
        self.console = console
        self._heartbeat = heartbeat
        self.interactive = console.is_terminal if interactive is None else interactive
        if every is None:
            env = os.environ.get("GHVPPC_PROGRESS_EVERY", "")
            try:
                every = float(env) if env else PLAIN_EVERY
            except ValueError:
                every = PLAIN_EVERY
        self.every = max(float(every), 0.0)
        self._clock = clock
        self._bar: Any = None
        self._task: Any = None
        self._stage = ""
        self._unit = ""
        self._total: int | None = None
        self._done = 0
        self._t_stage = 0.0
        self._t_line = -float("inf")
        self._lock = threading.Lock()
        self._first: tuple[float, int] | None = None  # (time, count) of the first progress
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------------ context
    def __enter__(self) -> Reporter:
        if self.interactive:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
            )

            self._bar = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TextColumn("{task.fields[last]}", markup=False),
                console=self.console,
                transient=False,
            )
            self._bar.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self._stop_heartbeat()
        if self._bar is not None:
            self._bar.stop()
            self._bar = None

    # ------------------------------------------------------------------ heartbeat
    def beat(self) -> bool:
        """Log a "still running" line if the stage logged nothing for :data:`HEARTBEAT` s.

        Called every few seconds by a background thread in plain mode (a long first
        step, e.g. the numba compilation of the first runs, is not silent); returns
        whether a line was logged.
        """
        with self._lock:
            if self._bar is not None or not self._stage:
                return False
            now = self._clock()
            if now - self._t_line < HEARTBEAT:
                return False
            self._t_line = now
            line = self._line(now, "")
            if self._done == 0 and self._stage == "runs":
                line += " (the first runs include compiling the numba kernels; cached after)"
            log.info("%s: still running, %s", self._stage, line)
            return True

    def _start_heartbeat(self) -> None:
        if self.interactive or not self._heartbeat or self._thread is not None:
            return
        self._stop.clear()

        def loop() -> None:
            while not self._stop.wait(min(self.every, HEARTBEAT) or HEARTBEAT):
                self.beat()

        self._thread = threading.Thread(target=loop, name="ghvppc-progress", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop the live bar or the heartbeat thread (``with`` does it on exit)."""
        self.__exit__(None, None, None)

    def _stop_heartbeat(self) -> None:
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
            self._thread = None

    # ------------------------------------------------------------------ stages
    def stage(self, name: str, total: int | None = None, unit: str = "", done: int = 0) -> None:
        """Begin a stage (``total`` steps of ``unit``, ``done`` of them already done)."""
        with self._lock:
            self._stage, self._total, self._unit, self._done = name, total, unit, done
            self._t_stage = self._clock()
            self._t_line = self._t_stage
            self._first = None
        self._start_heartbeat()
        what = f" ({plural(total, unit)})" if total is not None and unit else ""
        if done and total is not None:
            what = f" ({done:,}/{plural(total, unit)} already done)"
        what = f": started{what}"
        if self._bar is not None:
            self._task = self._bar.add_task(name, total=total, completed=done, last="")
            log.debug("%s%s", name, what)
        else:
            log.info("%s%s", name, what)

    def advance(self, n: int = 1, detail: str = "", completed: int | None = None) -> None:
        """Count ``n`` more steps done (or set ``completed``); ``detail`` names the last one."""
        self._done = completed if completed is not None else self._done + n
        if self._bar is not None:
            self._bar.update(self._task, completed=self._done, last=detail)
            return
        with self._lock:
            now = self._clock()
            if self._first is None and self._done > 0:
                self._first = (now, self._done)
            last = self._total is not None and self._done >= self._total
            if last or now - self._t_line < self.every:
                return
            self._t_line = now
            text = self._line(now, detail)
        log.info("%s: %s", self._stage, text)

    def end(self, summary: str = "") -> None:
        """End the current stage (one line with its count and duration)."""
        now = self._clock()
        elapsed = now - self._t_stage
        count = ""
        if self._total is not None:
            count = f"{self._done:,}/{plural(self._total, self._unit)} " if self._unit else ""
        text = f"{self._stage}: {count}done in {_hms(elapsed)}"
        if summary:
            text += f"; {summary}"
        if self._bar is not None:
            if self._task is not None:
                self._bar.update(self._task, last=summary or "done")
            log.debug("%s", text)
        else:
            log.info("%s", text)
        self._task = None
        with self._lock:
            self._stage = ""  # no heartbeat between stages

    def _line(self, now: float, detail: str) -> str:
        elapsed = now - self._t_stage
        if self._total:
            pct = 100.0 * self._done / self._total
            parts = [f"{self._done:,}/{plural(self._total, self._unit)} ({pct:.0f} %)"]
        else:
            parts = [plural(self._done, self._unit or "step")]
        parts.append(f"{_hms(elapsed)} elapsed")
        if self._total and self._first is not None and 0 < self._done < self._total:
            # rate since the first step finished: the first one carries start-up costs
            t1, n1 = self._first
            if self._done > n1 and now > t1:
                left = (now - t1) / (self._done - n1) * (self._total - self._done)
                parts.append(f"about {_hms(left)} left")
        if detail:
            parts.append(f"last {detail}")
        return ", ".join(parts)


def stderr_console() -> Console:
    """A console on ``sys.stderr`` (as it is at each use) that never truncates when piped."""
    return _Console(stderr=True, highlight=False, soft_wrap=True)


def stdout_console() -> Console:
    """A console on ``sys.stdout`` (as it is at each use) that never truncates when piped."""
    return _Console()

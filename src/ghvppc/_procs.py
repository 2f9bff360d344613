"""Child processes die with their parent.

:func:`die_with_parent` is the initializer of every worker pool of the package.
On Linux it asks the kernel to send ``SIGKILL`` to the worker when its parent
exits (``prctl(PR_SET_PDEATHSIG)``: the parent of a campaign worker is the
fork server, whose own parent is the driver), and it starts a daemon thread
that ends the worker as soon as the *driver* (``owner`` PID) is gone -- so a
SIGKILL of ``ghvppc campaign`` or ``ghvppc reproduce`` leaves no idle worker,
fork server or resource tracker behind.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading

__all__ = ["die_with_parent", "set_parent_death_signal"]

_PR_SET_PDEATHSIG = 1
#: how often the watch thread looks for the driver, s
POLL = 0.25


def set_parent_death_signal(sig: int = signal.SIGKILL) -> bool:
    """``prctl(PR_SET_PDEATHSIG, sig)`` on Linux; returns whether it was set."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0)) == 0
    except (OSError, AttributeError):  # pragma: no cover - no libc prctl
        return False


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except OSError:
        return False
    return False


def _watch(owner: int, parent: int) -> None:
    import time

    while True:
        if _gone(owner) or os.getppid() != parent:
            os._exit(1)
        time.sleep(POLL)


def die_with_parent(owner: int | None = None, ignore_sigint: bool = False) -> None:
    """Worker start-up: die when the parent (or the ``owner`` process) exits.

    Parameters
    ----------
    owner : int, optional
        PID of the driver process; the worker exits once it is gone (checked
        every 0.25 s by a daemon thread).
    ignore_sigint : bool
        Leave Ctrl-C to the driver (it stops the pool).
    """
    if ignore_sigint:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = os.getppid()
    set_parent_death_signal()
    if _gone(parent) or (owner is not None and _gone(owner)):
        os._exit(1)  # the parent died before the death signal was armed
    with contextlib.suppress(RuntimeError):
        threading.Thread(target=_watch, args=(owner or parent, parent), daemon=True,
                         name="ghvppc-parent-watch").start()  # fmt: skip

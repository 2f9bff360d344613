"""Modes of a linear rigid-body model: eigenvalues named by eigenvector participation.

A mode's name comes from the states that take part in it, measured by the
participation factors ``p_ki = |w_ki v_ki| / sum_k |w_ki v_ki|`` (``v`` right,
``w`` left eigenvectors, ``w_i^H v_i = 1``).  They are independent of the units
and scaling of the states, so m/s and rad can be compared.  The participation is
summed over groups of states and the largest group names the mode:

==================  ===========================  ======================================
group               states                       name
==================  ===========================  ======================================
short period        alpha, q                     ``short period``
directional         beta, r                      ``directional``
roll                p                            ``roll``
spiral / bank       mu                           ``spiral``
phugoid / height    gamma, h                     ``phugoid/height``
speed               V                            ``speed``
heading / position  chi, x, y                    ``heading/position`` (ignorable, lambda=0)
==================  ===========================  ======================================

A mode carried mostly by states outside these groups (a controller's states in a
closed loop) is named ``other (<state>)`` after its largest one.  Nothing depends on
the position of an eigenvalue in a list; the same names come out
for any state order or subset (a subset simply has fewer groups).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

GROUPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("short period", ("alpha", "q")),
    ("directional", ("beta", "r")),
    ("roll", ("p",)),
    ("spiral", ("mu",)),
    ("phugoid/height", ("gamma", "h")),
    ("speed", ("V",)),
    ("heading/position", ("chi", "x", "y")),
)


_GROUPED = frozenset(m for _g, members in GROUPS for m in members)


@dataclass(frozen=True)
class Mode:
    """One eigenvalue (or complex pair, listed once with Im > 0) of a linear model.

    Attributes
    ----------
    name : str
        Mode name from the participation (module docstring).
    eigenvalue : complex
        1/s.
    damping : float
        ``-Re(lambda) / |lambda|`` (1 for a stable real root, -1 for an unstable one;
        NaN for lambda = 0).
    natural_frequency : float
        ``|lambda|``, rad/s.
    time_to_double : float or None
        ``ln 2 / Re(lambda)`` for Re > 0, s.
    time_to_half : float or None
        ``ln 2 / -Re(lambda)`` for Re < 0, s.
    participation : dict
        Participation factor of every state (sums to 1).
    """

    name: str
    eigenvalue: complex
    damping: float
    natural_frequency: float
    time_to_double: float | None
    time_to_half: float | None
    participation: dict[str, float]

    @property
    def oscillatory(self) -> bool:
        """Complex pair."""
        return abs(self.eigenvalue.imag) > 0.0

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (eigenvalue as real and imaginary part)."""
        return {
            "name": self.name,
            "real": self.eigenvalue.real,
            "imag": self.eigenvalue.imag,
            "damping": None if math.isnan(self.damping) else self.damping,
            "natural_frequency": self.natural_frequency,
            "time_to_double": self.time_to_double,
            "time_to_half": self.time_to_half,
            "participation": dict(self.participation),
        }


def participation_factors(A: NDArray[np.float64]) -> tuple[NDArray[np.complex128], NDArray]:
    """Eigenvalues and the participation matrix ``P[k, i]`` (state k in mode i)."""
    import scipy.linalg

    w, vl, vr = scipy.linalg.eig(np.asarray(A, dtype=float), left=True, right=True)
    P = np.abs(vl.conj() * vr)
    P = P / np.where(P.sum(axis=0) > 0, P.sum(axis=0), 1.0)
    return w, P


def modes(sys: Any, *, imag_tol: float = 1e-12) -> list[Mode]:
    """Name the modes of a linear model (a ``control.StateSpace`` with named states).

    Parameters
    ----------
    sys : control.StateSpace or tuple of (A, state names)
        Linear model, e.g. from :func:`ghvppc.linearize`.
    imag_tol : float
        ``|Im lambda|`` below ``imag_tol * max(|lambda|, 1)`` counts as a real root
        (the eigen-solver's rounding).

    Returns
    -------
    list of Mode
        Sorted by decreasing real part (most unstable first); a complex pair once.
    """
    if isinstance(sys, tuple):
        A, names = sys
    else:
        A, names = sys.A, list(sys.state_labels)
    names = list(names)
    w, P = participation_factors(A)
    index = {n: i for i, n in enumerate(names)}
    out = []
    for i, lam in enumerate(w):
        if lam.imag < -imag_tol * max(abs(lam), 1.0):
            continue  # the conjugate is listed
        lam = complex(lam.real, 0.0) if abs(lam.imag) <= imag_tol * max(abs(lam), 1.0) else lam
        scores = []
        for gname, members in GROUPS:
            s = sum(P[index[m], i] for m in members if m in index)
            scores.append((s, gname))
        best, name = max(scores)
        rest = 1.0 - sum(sc for sc, _ in scores)
        if rest > best:  # mostly states outside the groups (e.g. a controller's)
            top = max((P[k, i], n) for k, n in enumerate(names) if n not in _GROUPED)[1]
            name = f"other ({top})"
        wn = abs(lam)
        damping = -lam.real / wn if wn > 0 else float("nan")
        re = lam.real
        out.append(
            Mode(
                name=name,
                eigenvalue=complex(lam),
                damping=float(damping),
                natural_frequency=float(wn),
                time_to_double=math.log(2.0) / re if re > 0 else None,
                time_to_half=math.log(2.0) / -re if re < 0 else None,
                participation={n: float(P[index[n], i]) for n in names},
            )
        )
    out.sort(key=lambda m: (-m.eigenvalue.real, m.eigenvalue.imag))
    return out


__all__ = ["GROUPS", "Mode", "modes", "participation_factors"]

"""Layout of the per-step controller diagnostics row (channels alpha, beta, mu).

Declared once (:mod:`ghvppc._layout`); the constant block is written by
``python tools/layouts.py``.  Every entry is a per-channel triple; the results export
entry ``name`` as the series ``f"{name}_{channel}"`` (``rho_lower_alpha``, ...) with the
entry's unit.  Entries tagged ``"ppc"`` are exported for PPC controllers only; ``e``
is exported from the state and the command instead (``e_alpha``, ...).
"""

from __future__ import annotations

from ghvppc._layout import Entry, Layout, entry

CHANNELS: tuple[str, ...] = ("alpha", "beta", "mu")
RATE_CHANNELS: tuple[str, ...] = ("q", "r", "p")
SURFACES: tuple[str, ...] = ("delta_e", "delta_a", "delta_r")


def _diag(
    const: str,
    name: str,
    unit: str,
    doc: str,
    labels: tuple[str, ...],
    *,
    export: bool = True,
    tags: tuple[str, ...] = (),
) -> Entry:
    """A per-channel diagnostics triple (its series' long name is kept as results had it)."""
    return entry(
        const,
        name,
        unit,
        doc,
        size=3,
        labels=labels,
        long_name=f"controller diagnostic {name}",
        export=export,
        tags=tags,
    )


DIAGNOSTICS = Layout(
    "controller diagnostics",
    [
        _diag("G_E", "e", "rad", "tracking error e = actual - command", CHANNELS, export=False),
        _diag("G_RHO_L", "rho_lower", "rad", "lower performance bound", CHANNELS, tags=("ppc",)),
        _diag("G_RHO_U", "rho_upper", "rad", "upper performance bound", CHANNELS, tags=("ppc",)),
        _diag("G_EPS", "eps", "1", "transformed (virtual) error", CHANNELS, tags=("ppc",)),
        _diag("G_RESET", "pcr_reset", "1", "1.0 at a PCR reset step", CHANNELS, tags=("ppc",)),
        _diag("G_SIGMA_O", "sigma_outer", "1", "outer-loop sliding variable", CHANNELS),
        _diag("G_OMEGA_V", "omega_v", "rad/s", "virtual rate command omega_v", RATE_CHANNELS),
        _diag("G_SIGMA_I", "sigma_inner", "rad/s", "inner-loop sliding variable", RATE_CHANNELS),
        _diag(
            "G_OUTSIDE",
            "outside",
            "1",
            "1.0 when the error is at or outside its bounds",
            CHANNELS,
            tags=("ppc",),
        ),
        _diag(
            "G_OMEGA_DDOT",
            "omega_dot_d",
            "rad/s^2",
            "derivative of the rate command used by the inner loop",
            RATE_CHANNELS,
        ),
        _diag(
            "G_SAT",
            "saturated",
            "1",
            "1.0 when the surface command was clipped (amplitude) or rate-limited",
            SURFACES,
        ),
        _diag(
            "G_EPS_REF",
            "eps_ref",
            "1",
            "reference of the virtual error: the outer loop drives eps - eps_ref to zero "
            "(NPPC zero-error target: eps_ref = T2(0); else 0)",
            CHANNELS,
        ),
    ],
    size_const="N_DIAG",
)

# <layout DIAGNOSTICS>
G_E = 0  # 3 x e [rad]
G_RHO_L = 3  # 3 x rho_lower [rad]
G_RHO_U = 6  # 3 x rho_upper [rad]
G_EPS = 9  # 3 x eps [1]
G_RESET = 12  # 3 x pcr_reset [1]
G_SIGMA_O = 15  # 3 x sigma_outer [1]
G_OMEGA_V = 18  # 3 x omega_v [rad/s]
G_SIGMA_I = 21  # 3 x sigma_inner [rad/s]
G_OUTSIDE = 24  # 3 x outside [1]
G_OMEGA_DDOT = 27  # 3 x omega_dot_d [rad/s^2]
G_SAT = 30  # 3 x saturated [1]
G_EPS_REF = 33  # 3 x eps_ref [1]
N_DIAG = 36  # floats in controller diagnostics
# </layout>
DIAGNOSTICS.verify(globals())

#: (name, offset, per-channel names, unit) for result export
DIAG_GROUPS: tuple[tuple[str, int, tuple[str, ...], str], ...] = tuple(
    (e.name, DIAGNOSTICS.index(e.name), e.labels, e.unit) for e in DIAGNOSTICS.entries
)

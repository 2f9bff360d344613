"""The aero database's packed arrays: the 28 pieces and the six total coefficients.

A *piece* is one polynomial of the database (``CL_alpha``: the alpha part of CL, ...);
the kernels write the 28 values into one float64 array and assemble the six totals
from it (:func:`ghvppc.aero.kernels.assemble_totals`).  Declared once
(:mod:`ghvppc._layout`); the constant blocks are written by ``python tools/layouts.py``.
The packaged JSON names its polynomials with these entry names (checked at load).
"""

from __future__ import annotations

from ghvppc._layout import Entry, Layout, entry

_COEF = {
    "CL": "lift",
    "CD": "drag",
    "CY": "side-force",
    "Cl": "rolling-moment",
    "Cm": "pitching-moment",
    "Cn": "yawing-moment",
}
_PART = {
    "alpha": ("alpha", "1"),
    "beta": ("beta (multiplies beta)", "1/rad"),
    "de": ("left elevon", "1"),
    "da": ("right elevon", "1"),
    "dr": ("rudder", "1"),
    "p": ("roll-rate derivative (multiplies p b/(2V))", "1"),
    "q": ("pitch-rate derivative (multiplies q c/(2V))", "1"),
    "r": ("yaw-rate derivative (multiplies r b/(2V))", "1"),
}
_CONST = {"CL": "CL", "CD": "CD", "CY": "CY", "Cl": "CLL", "Cm": "CM", "Cn": "CN"}


def _piece(name: str) -> Entry:
    coef, part = name.split("_")
    what, unit = _PART[part]
    return entry(f"{_CONST[coef]}_{part.upper()}", name, unit, f"{_COEF[coef]} coefficient, {what}")


PIECES = Layout(
    "aero pieces",
    [
        _piece(n)
        for n in (
            "CL_alpha",
            "CL_de",
            "CL_da",
            "CD_alpha",
            "CD_de",
            "CD_da",
            "CD_dr",
            "CY_beta",
            "CY_de",
            "CY_da",
            "CY_dr",
            "Cl_beta",
            "Cl_de",
            "Cl_da",
            "Cl_dr",
            "Cl_p",
            "Cl_r",
            "Cm_alpha",
            "Cm_de",
            "Cm_da",
            "Cm_dr",
            "Cm_q",
            "Cn_beta",
            "Cn_de",
            "Cn_da",
            "Cn_dr",
            "Cn_p",
            "Cn_r",
        )
    ],
    size_const="N_PIECES",
)
# <layout PIECES>
CL_ALPHA = 0  # CL_alpha [1]
CL_DE = 1  # CL_de [1]
CL_DA = 2  # CL_da [1]
CD_ALPHA = 3  # CD_alpha [1]
CD_DE = 4  # CD_de [1]
CD_DA = 5  # CD_da [1]
CD_DR = 6  # CD_dr [1]
CY_BETA = 7  # CY_beta [1/rad]
CY_DE = 8  # CY_de [1]
CY_DA = 9  # CY_da [1]
CY_DR = 10  # CY_dr [1]
CLL_BETA = 11  # Cl_beta [1/rad]
CLL_DE = 12  # Cl_de [1]
CLL_DA = 13  # Cl_da [1]
CLL_DR = 14  # Cl_dr [1]
CLL_P = 15  # Cl_p [1]
CLL_R = 16  # Cl_r [1]
CM_ALPHA = 17  # Cm_alpha [1]
CM_DE = 18  # Cm_de [1]
CM_DA = 19  # Cm_da [1]
CM_DR = 20  # Cm_dr [1]
CM_Q = 21  # Cm_q [1]
CN_BETA = 22  # Cn_beta [1/rad]
CN_DE = 23  # Cn_de [1]
CN_DA = 24  # Cn_da [1]
CN_DR = 25  # Cn_dr [1]
CN_P = 26  # Cn_p [1]
CN_R = 27  # Cn_r [1]
N_PIECES = 28  # floats in aero pieces
# </layout>
PIECES.verify(globals())

TOTALS = Layout(
    "aero totals",
    [
        entry("T_CL", "CL", "1", "lift coefficient (stability axes)"),
        entry("T_CD", "CD", "1", "drag coefficient"),
        entry("T_CY", "CY", "1", "side-force coefficient (body y)"),
        entry("T_CLL", "Cl", "1", "rolling-moment coefficient (about the moment reference centre)"),
        entry("T_CM", "Cm", "1", "pitching-moment coefficient (about the moment reference centre)"),
        entry("T_CN", "Cn", "1", "yawing-moment coefficient (about the moment reference centre)"),
    ],
    size_const="N_TOTALS",
)
# <layout TOTALS>
T_CL = 0  # CL [1]
T_CD = 1  # CD [1]
T_CY = 2  # CY [1]
T_CLL = 3  # Cl [1]
T_CM = 4  # Cm [1]
T_CN = 5  # Cn [1]
N_TOTALS = 6  # floats in aero totals
# </layout>
TOTALS.verify(globals())

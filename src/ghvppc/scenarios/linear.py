"""Loop transfer functions and stability margins of the linear built-ins (PID, LQR).

At a scenario's initial trim point the plant is replaced by its exact linear model
(:func:`ghvppc.vehicle.linearize.linearize`, nine rigid-body states) and the
controller by its linearisation about zero error:

* **LQR** (:mod:`ghvppc.control.fixed`) is linear already: ``du = G [e_alpha, e_beta,
  e_mu, p, q, r]`` with the gain the scenario builds.
* **PID** (:mod:`ghvppc.control.pid`), continuous-time form of the sampled law
  (``dt -> 0``; the dirty derivative ``tau_d e_f' = e - e_f``)::

      y   = -Kp_a e - Ki_a I_a - Kd_a (e - e_f) / tau_d,   I_a' = e
      e_w = omega - g_s^{-1} y,                             I_w' = e_w     (omega = q, r, p)
      du  = g_f^{-1} (-Kp_w e_w - Ki_w I_w)

  ``g_s`` and ``g_f`` are frozen at the trim point: the law multiplies them by
  quantities that are zero there, so their variation does not enter the first-order
  model; ``g_f`` is the exact deflection Jacobian of the nominal angular
  acceleration, i.e. the (q, r, p) rows of the linear model's ``B``.  The command
  feedforward, the integrator clamps and the anti-windup act only off the linear
  regime (zero command rate, no saturation).

**Loops broken at the actuator input.**  With ``G(s)`` the map from the deflection
perturbation ``du`` the plant receives to the one the controller asks for (the
loop closes with ``du = du_c``), loop ``i`` is opened at surface ``i`` while the
other two stay closed; its loop transfer function in the negative-feedback
convention is ``L_i(s) = -(du_c,i / w_i)`` (``w_i`` injected at surface ``i``), so
the closed loop is ``1 / (1 + L_i)``.  Gain, phase and delay margins come from
:func:`control.stability_margins` on ``L_i`` (all crossings; because the open loop
is unstable, the gain margin is a band ``[gm_lower, gm_upper]`` of loop-gain factors
that keep the closed loop stable).  The sampling (ZOH at ``dt``, about ``dt/2`` of
delay) is not in the model; compare it with the delay margin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["LoopAnalysis", "LoopMargins", "broken_loop", "loop_analysis"]

SURFACES = ("delta_e", "delta_a", "delta_r")


@dataclass(frozen=True)
class LoopMargins:
    """Margins of one loop broken at one surface's actuator input.

    Attributes
    ----------
    name : str
        Surface at which the loop is broken.
    gain_margin : float
        Upper gain margin (factor > 1; ``inf`` if none).
    gain_margin_lower : float
        Lower gain margin (factor < 1 below which the loop goes unstable; 0 if none).
    gain_crossover_freq : float
        Phase-crossover frequency of the upper gain margin, rad/s (NaN if none).
    phase_margin_deg : float
        Smallest phase margin over the gain crossovers, deg (``inf`` if none).
    phase_crossover_freq : float
        Gain-crossover frequency of that phase margin, rad/s.
    delay_margin : float
        Smallest ``pm / w_c`` over the gain crossovers, s (``inf`` if none).
    """

    name: str
    gain_margin: float
    gain_margin_lower: float
    gain_crossover_freq: float
    phase_margin_deg: float
    phase_crossover_freq: float
    delay_margin: float

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready (``inf`` as a string)."""
        return {k: (v if not isinstance(v, float) or math.isfinite(v) else str(v))
                for k, v in self.__dict__.items()}  # fmt: skip


@dataclass
class LoopAnalysis:
    """The linear loops of one controller at a scenario's trim point."""

    scenario: str
    controller: str
    plant: Any
    controller_ss: Any
    loops: list[LoopMargins]
    loop_tfs: list[Any]
    closed_loop_poles: NDArray[np.complex128]
    trim: dict[str, Any] = field(default_factory=dict)

    def closed_loop_modes(self) -> list[Any]:
        """Closed-loop modes named by the participation of the plant states."""
        from ghvppc.vehicle.modes import modes

        Ag, Bg, Cg, Dg = _open_loop(self.plant, self.controller_ss)
        M = np.linalg.inv(np.eye(3) - Dg)
        names = list(self.plant.state_labels) + list(self.controller_ss.state_labels)
        return modes((Ag + Bg @ M @ Cg, names))

    @property
    def closed_loop_max_real(self) -> float:
        """Largest real part of the closed-loop poles, 1/s (< 0: stable)."""
        return float(np.max(self.closed_loop_poles.real))

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "scenario": self.scenario,
            "controller": self.controller,
            "trim": self.trim,
            "closed_loop_max_real": self.closed_loop_max_real,
            "closed_loop_modes": [
                {"name": m.name, "real": m.eigenvalue.real, "imag": m.eigenvalue.imag}
                for m in self.closed_loop_modes()
            ],
            "loops": [lp.as_dict() for lp in self.loops],
        }


def _pid_controller(CP: NDArray[np.float64], sys: Any) -> Any:
    """Linear PID: inputs the plant's states, outputs the deflection increments."""
    import control

    from ghvppc.control import pid as Q

    names = list(sys.state_labels)
    n = len(names)
    ia = [names.index(s) for s in ("alpha", "beta", "mu")]
    iw = [names.index(s) for s in ("q", "r", "p")]
    a = sys.trim.alpha
    b = sys.trim.beta
    sa, ca, sb, cb = math.sin(a), math.cos(a), math.sin(b), math.cos(b)
    # omega_c = Ginv y  (gs_solve_trig: q = y0 + sb y2, r = -ca y1 + sa cb y2, p = sa y1 + ca cb y2)
    Ginv = np.array([[1.0, 0.0, sb], [0.0, -ca, sa * cb], [0.0, sa, ca * cb]])
    gf = sys.B[iw, :]  # rows q, r, p
    gf_inv = np.linalg.inv(gf)
    kpa = np.diag(CP[Q.PID_PARAMS.slice("kp_angle")])
    kia = np.diag(CP[Q.PID_PARAMS.slice("ki_angle")])
    kda = np.diag(CP[Q.PID_PARAMS.slice("kd_angle")])
    kpw = np.diag(CP[Q.PID_PARAMS.slice("kp_rate")])
    kiw = np.diag(CP[Q.PID_PARAMS.slice("ki_rate")])
    tau = float(CP[Q.QP_TAU_D])
    Se = np.zeros((3, n))  # e = Se x
    Se[range(3), ia] = 1.0
    Sw = np.zeros((3, n))  # omega = Sw x
    Sw[range(3), iw] = 1.0
    # controller states z = [I_a, I_w, e_f]; y = Yx x + Yz z
    Yx = -(kpa + kda / tau) @ Se
    Yz = np.hstack([-kia, np.zeros((3, 3)), kda / tau])
    # e_w = Sw x - Ginv y
    Ewx = Sw - Ginv @ Yx
    Ewz = -Ginv @ Yz
    zn = [f"I_{s}" for s in ("alpha", "beta", "mu")] + [f"I_{s}" for s in ("q", "r", "p")]
    zn += [f"ef_{s}" for s in ("alpha", "beta", "mu")]
    Ac = np.zeros((len(zn), len(zn)))
    Bc = np.zeros((len(zn), n))
    Bc[0:3] = Se
    Ac[3:6] = Ewz
    Bc[3:6] = Ewx
    Ac[6:9, 6:9] = -np.eye(3) / tau
    Bc[6:9] = Se / tau
    # du = gf_inv (-kpw e_w - kiw I_w)
    Cc = gf_inv @ (-kpw @ Ewz - kiw @ np.hstack([np.zeros((3, 3)), np.eye(3), np.zeros((3, 3))]))
    Dc = gf_inv @ (-kpw @ Ewx)
    return control.ss(Ac, Bc, Cc, Dc, inputs=names, outputs=[f"{s}_c" for s in SURFACES],
                      states=zn, name="pid")  # fmt: skip


def _lqr_controller(CP: NDArray[np.float64], sys: Any) -> Any:
    import control

    from ghvppc.control.fixed import FEEDBACK, FIXED_PARAMS, N_Z

    _FEEDBACK_STATES = [n.removeprefix("e_") for n in FEEDBACK.names]  # alpha, ..., r
    names = list(sys.state_labels)
    G = np.asarray(CP[FIXED_PARAMS.slice("gains")], dtype=float).reshape(3, N_Z)
    D = np.zeros((3, len(names)))
    for j, s in enumerate(_FEEDBACK_STATES):
        D[:, names.index(s)] = G[:, j]
    return control.ss(np.zeros((0, 0)), np.zeros((0, len(names))), np.zeros((3, 0)), D,
                      inputs=names, outputs=[f"{s}_c" for s in SURFACES], name="lqr")  # fmt: skip


def _open_loop(plant: Any, ctrl: Any) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """``G``: plant input du (3) -> controller output du_c (3), as matrices."""
    A, B = plant.A, plant.B
    Ac, Bc, Cc, Dc = ctrl.A, ctrl.B, ctrl.C, ctrl.D
    n, m = A.shape[0], Ac.shape[0]
    Ag = np.block([[A, np.zeros((n, m))], [Bc @ plant.C, Ac]])
    Bg = np.vstack([B, np.zeros((m, 3))])
    Cg = np.hstack([Dc @ plant.C, Cc])
    Dg = np.zeros((3, 3))
    return Ag, Bg, Cg, Dg


def broken_loop(plant: Any, ctrl: Any, i: int, gains: NDArray | None = None) -> Any:
    """``L_i(s)``: the loop opened at surface ``i``, the other two closed (times ``gains``)."""
    import control

    Ag, Bg, Cg, Dg = _open_loop(plant, ctrl)
    S = np.diag([0.0 if j == i else (1.0 if gains is None else gains[j]) for j in range(3)])
    E = np.zeros((3, 1))
    E[i, 0] = 1.0
    M = np.linalg.inv(np.eye(3) - S @ Dg)
    A = Ag + Bg @ M @ S @ Cg
    B = Bg @ M @ E
    C = Cg[i : i + 1] + Dg[i : i + 1] @ M @ S @ Cg
    D = Dg[i : i + 1] @ M @ E
    return control.ss(A, B, -C, -D, inputs=[f"w_{SURFACES[i]}"],
                      outputs=[f"L_{SURFACES[i]}"])  # fmt: skip


def closed_loop_poles(plant: Any, ctrl: Any, gains: NDArray | None = None) -> NDArray:
    """Poles of the closed loop ``du = diag(gains) du_c`` (default all 1)."""
    Ag, Bg, Cg, Dg = _open_loop(plant, ctrl)
    K = np.eye(3) if gains is None else np.diag(gains)
    M = np.linalg.inv(np.eye(3) - K @ Dg)
    return np.linalg.eigvals(Ag + Bg @ M @ K @ Cg)


def _margins(name: str, L: Any) -> LoopMargins:
    import control

    gm, pm, _sm, wpc, wgc, _wms = control.stability_margins(L, returnall=True)
    gm, pm, wpc, wgc = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (gm, pm, wpc, wgc))
    up = [(g, w) for g, w in zip(gm, wpc, strict=False) if g > 1.0 and np.isfinite(g)]
    low = [(g, w) for g, w in zip(gm, wpc, strict=False) if 0.0 < g < 1.0]
    gmu, wu = min(up) if up else (math.inf, math.nan)
    gml = max(low)[0] if low else 0.0
    pms = [(abs(p), w, p) for p, w in zip(pm, wgc, strict=False) if np.isfinite(p) and w > 0]
    if pms:
        _a, wc, p = min(pms)
        delays = [(p_ % 360.0 if p_ < 0 else p_) * math.pi / 180.0 / w for _a2, w, p_ in pms]
        dm = min(delays)
    else:
        p, wc, dm = math.inf, math.nan, math.inf
    return LoopMargins(name, float(gmu), float(gml), float(wu), float(p), float(wc), float(dm))


def loop_analysis(scenario: Any, controller: str) -> LoopAnalysis:
    """Linear loops and margins of ``controller`` (``pid`` or ``lqr``) at ``scenario``'s trim.

    Parameters
    ----------
    scenario : str, Scenario or mapping
        Scenario whose initial trim point, nominal plant and controller settings
        are used.
    controller : {"pid", "lqr"}
        Linear built-in.

    Returns
    -------
    LoopAnalysis
    """
    from ghvppc.scenarios.controllers import build_controller
    from ghvppc.scenarios.loader import load_scenario
    from ghvppc.vehicle.linearize import RIGID_STATES, linearize

    if controller not in ("pid", "lqr"):
        raise ValueError(
            f"loop analysis covers the linear built-ins pid and lqr, not {controller!r}"
        )
    sc = load_scenario(scenario)
    ic = sc.initial
    if not ic.trim or ic.gamma_deg != 0.0 or ic.p or ic.q or ic.r:
        raise ValueError(
            f"scenario {sc.name!r}: loop analysis needs a trimmed start, gamma = 0, zero rates"
        )
    model = sc.plant.nominal()
    plant = linearize(ic.V, ic.h, math.radians(ic.alpha_deg), beta=math.radians(ic.beta_deg),
                      mu=math.radians(ic.mu_deg), plant=model, states=RIGID_STATES)  # fmt: skip
    x0 = np.array(plant.trim.state)
    built = build_controller(controller, model, x0, overrides=sc.controller_params.get(controller))
    CP = np.asarray(built.params, dtype=float)
    ctrl = _pid_controller(CP, plant) if controller == "pid" else _lqr_controller(CP, plant)
    tfs = [broken_loop(plant, ctrl, i) for i in range(3)]
    loops = [_margins(SURFACES[i], tfs[i]) for i in range(3)]
    return LoopAnalysis(
        scenario=sc.name,
        controller=controller,
        plant=plant,
        controller_ss=ctrl,
        loops=loops,
        loop_tfs=tfs,
        closed_loop_poles=closed_loop_poles(plant, ctrl),
        trim=plant.trim.as_dict(),
    )

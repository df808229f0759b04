"""The plant's right-hand side, eqs. (1)-(4), for any friction law, and the RK4 sub-steps over it.

:class:`~ebrake_sim.plant.Plant` integrates segments whose two curves are Burckhardt with its
own inline copy of this arithmetic (the fast path, docs/sim.md); every other segment (a
magic-formula, Kiencke or any ``FrictionLaw`` surface under a wheel) goes through
:func:`integrate`. Both do the same operations in the same order, so on a Burckhardt runway they
agree bit for bit (``tests/test_sim_plant_laws.py`` holds them equal).
"""

from __future__ import annotations

from collections.abc import Callable

from ebrake_common.actuator import lag_response

Scalar = Callable[[float], float]


def forces(
    v: float, wl: float, wr: float, r: float, load_static: float, load_lift: float, mu_l: Scalar, mu_r: Scalar
) -> tuple[float, float, float, float, float, float, float, float]:
    """Tire forces at ground speed ``v`` (m/s) and wheel rates ``wl``, ``wr`` (rad/s).

    F_z = max(0, Q_g M g - Q_g K_P v^2), lambda_i = 1 - w_i r / v, F_x,i = mu_i(lambda_i) F_z with
    mu odd in lambda (``FrictionLaw.scalar_functions``).

    Returns
    -------
    tuple of float
        (F_x,L, F_x,R, v^2, F_z, lambda_L, lambda_R, mu_L, mu_R), N, m^2/s^2, N, 1.
    """
    vv = v * v
    fz = load_static - load_lift * vv
    if fz < 0.0:
        fz = 0.0
    ratio = r / v
    sl = 1.0 - wl * ratio
    sr = 1.0 - wr * ratio
    ml = mu_l(sl)
    mr = mu_r(sr)
    return ml * fz, mr * fz, vv, fz, sl, sr, ml, mr


def integrate(
    state: tuple[float, ...],
    angles: tuple[float, float],
    command: tuple[float, float],
    n: int,
    sub: tuple[float, ...],
    constants: tuple[float, ...],
    laws: tuple[Scalar, Scalar],
    track_angles: bool,
) -> tuple[float, ...]:
    """``n`` classical RK4 sub-steps of the wheel and aircraft dynamics under a held command.

    J dw_i/dt = q_i = r F_x,i - T_i (>= 0 at w_i <= 0: a brake cannot drive a wheel backwards),
    -M dv/dt = p = F_x,L + F_x,R + K_D v^2, dx/dt = v; the actuator torque at the stage times is its
    exact solution (``actuator.lag_response``). 1/J and -1/M are folded into the step sizes.

    Parameters
    ----------
    state : tuple of float
        (x, v, w_L, w_R, T_L, T_R, F_x,L, F_x,R, v^2) at the start, the forces evaluated there.
    angles : tuple of float
        Wheel angles (left, right), rad (integrated only when ``track_angles``).
    command : tuple of float
        Saturated brake command (left, right), N m.
    n : int
        Sub-steps, >= 1.
    sub : tuple of float
        ``Plant._substeps(n)``: h, h/2, h/6, the actuator decays, h/J, h/2J, h/6J, -h/M, -h/2M, -h/6M.
    constants : tuple of float
        ``Plant._step_constants``: T_max, tau, R, R tau, -R tau, r, Q_g M g, Q_g K_P, K_D.
    laws : tuple of callable
        Scalar mu of the left and the right wheel's surface.
    track_angles : bool
        Integrate the wheel angles (for the encoder).

    Returns
    -------
    tuple of float
        (x, v, w_L, w_R, T_L, T_R, F_x,L, F_x,R, v^2, F_z, lambda_L, lambda_R, mu_L, mu_R, angle_L,
        angle_R) after the sub-steps; v is NaN if the integration overflowed.
    """
    _, tau, rate, band, nband, r, load_static, load_lift, k_drag = constants
    h, h2, h6, decay_half, decay_full, hj, h2j, h6j, hm, h2m, h6m = sub
    mu_l, mu_r = laws
    cl, cr = command
    x, v, wl, wr, tl, tr, fl, fr, vv = state
    al_, ar_ = angles
    fz = sl = sr = ml = mr = 0.0
    try:
        for _ in range(n):
            e = cl - tl
            if e >= nband and e <= band:
                tlh, tl1 = cl - e * decay_half, cl - e * decay_full
            else:
                tlh = lag_response(tl, cl, h2, decay_half, tau, rate)
                tl1 = lag_response(tl, cl, h, decay_full, tau, rate)
            e = cr - tr
            if e >= nband and e <= band:
                trh, tr1 = cr - e * decay_half, cr - e * decay_full
            else:
                trh = lag_response(tr, cr, h2, decay_half, tau, rate)
                tr1 = lag_response(tr, cr, h, decay_full, tau, rate)
            # Stage 1 from the forces already evaluated at the start; stages 2-4 evaluate them.
            q1l, q1r, p1 = _slopes(fl, fr, vv, wl, wr, tl, tr, r, k_drag)
            v2, wl2, wr2 = v + h2m * p1, wl + h2j * q1l, wr + h2j * q1r
            fl, fr, vv = forces(v2, wl2, wr2, r, load_static, load_lift, mu_l, mu_r)[:3]
            q2l, q2r, p2 = _slopes(fl, fr, vv, wl2, wr2, tlh, trh, r, k_drag)
            v3, wl3, wr3 = v + h2m * p2, wl + h2j * q2l, wr + h2j * q2r
            fl, fr, vv = forces(v3, wl3, wr3, r, load_static, load_lift, mu_l, mu_r)[:3]
            q3l, q3r, p3 = _slopes(fl, fr, vv, wl3, wr3, tlh, trh, r, k_drag)
            v4, wl4, wr4 = v + hm * p3, wl + hj * q3l, wr + hj * q3r
            fl, fr, vv = forces(v4, wl4, wr4, r, load_static, load_lift, mu_l, mu_r)[:3]
            q4l, q4r, p4 = _slopes(fl, fr, vv, wl4, wr4, tl1, tr1, r, k_drag)
            x += h6 * (v + 2.0 * (v2 + v3) + v4)
            if track_angles:
                al_ += h6 * (wl + 2.0 * (wl2 + wl3) + wl4)
                ar_ += h6 * (wr + 2.0 * (wr2 + wr3) + wr4)
            v += h6m * (p1 + 2.0 * (p2 + p3) + p4)
            wl += h6j * (q1l + 2.0 * (q2l + q3l) + q4l)
            wr += h6j * (q1r + 2.0 * (q2r + q3r) + q4r)
            # A stage may overshoot a stopping wheel slightly below zero; the brake holds it at 0.
            if wl < 0.0:
                wl = 0.0
            if wr < 0.0:
                wr = 0.0
            tl, tr = tl1, tr1
            fl, fr, vv, fz, sl, sr, ml, mr = forces(v, wl, wr, r, load_static, load_lift, mu_l, mu_r)
    except (ZeroDivisionError, OverflowError):
        v = float("nan")  # diverged: the plant keeps its last finite state
    return (x, v, wl, wr, tl, tr, fl, fr, vv, fz, sl, sr, ml, mr, al_, ar_)


def _slopes(
    fl: float, fr: float, vv: float, wl: float, wr: float, tl: float, tr: float, r: float, k_drag: float
) -> tuple[float, float, float]:
    """(J dw_L/dt, J dw_R/dt, -M dv/dt) from the forces at a stage, N m and N."""
    ql = r * fl - tl
    if wl <= 0.0 and ql < 0.0:
        ql = 0.0
    qr = r * fr - tr
    if wr <= 0.0 and qr < 0.0:
        qr = 0.0
    return ql, qr, fl + fr + k_drag * vv

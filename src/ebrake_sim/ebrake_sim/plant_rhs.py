"""The plant's right-hand side, eqs. (1)-(4), written once, and the RK4 sub-steps generated from it.

    M dv/dt   = -F_x,L - F_x,R - K_D v^2
    J dw_i/dt = r F_x,i - T_b,i,   F_x,i = mu_i(lambda_i) F_z(v),   lambda_i = (v - r w_i) / v

with F_z(v) = max(0, Q_g M g - Q_g K_P v^2) (eq. 3, lift unloading), integrated with classical RK4
under a held command; the actuator torque enters at the stage times through its exact solution
(``actuator.lag_response``). A brake cannot drive a wheel backwards: w >= 0, and a stopped wheel
stays stopped while the brake torque holds it (r F_x <= T_b). For negative slip (the wheel faster
than the ground, e.g. free roll under drag) the friction is the odd extension
mu(-lambda) = -mu(lambda), which bounds it by the peak.

Why sub-steps: the wheel-slip dynamics are stiff at low slip and low speed. Linearised, a wheel
relaxes at rate rho = r^2 F_z |dmu/dlambda| / (J v): on dry asphalt at free roll, about 1,300 1/s
at 50 m/s and 18,000 1/s at 5 m/s with the P180 values, beyond RK4's stability limit
(rho h < 2.79) at 1 kHz. Each step is therefore split into n equal RK4 sub-steps with
rho dt / n <= stiffness_step (rho from the state at the start of the step); near the friction peak
dmu/dlambda -> 0 and n = 1. The step, and so the measurement and command rate, stays dt.

Each equation is written once below, as the line of Python that evaluates it (``_load``,
``_tire``, ``_wheel_torque``, ``_retarding``). :func:`compile_rhs` assembles those lines into the
integrator of one pair of friction laws and compiles it: the sub-step loop with the right-hand
side written out at each of its evaluations, and each wheel's law written inline where the law
offers its scalar form as statements (``scalar_source()``: Burckhardt) or called
(``scalar_functions()``) where it does not. Generated rather than called because CPython's
function calls are costly next to this arithmetic (docs/sim.md, Benchmark). The generated code is
what a hand-inlined integrator is, operation for operation, so its results do not depend on which
law is inlined and which is called (``tests/test_sim_plant_laws.py``). An integrator's generated
code is its ``source`` and is registered with :mod:`linecache`, so tracebacks show its lines.
"""

from __future__ import annotations

import functools
import itertools
import linecache
import math
from collections.abc import Callable
from dataclasses import dataclass

from ebrake_common.actuator import lag_response
from ebrake_common.friction_law import FrictionLaw, ScalarSource

_NAMES = itertools.count()

STEP_OUTPUTS = ("x", "v", "wl", "wr", "tl", "tr", "fl", "fr", "vv", "fz", "sl", "sr", "ml", "mr", "al", "ar", "n")
"""Order of an integrator's ``step`` result: x, v, w_L, w_R, T_L, T_R, F_x,L, F_x,R, v^2, F_z,
lambda_L, lambda_R, mu_L, mu_R, the wheel angles, and the sub-steps the next step needs."""
EVALUATE_OUTPUTS = ("fl", "fr", "vv", "fz", "sl", "sr", "ml", "mr", "n")
"""Order of an integrator's ``evaluate`` result (names as in ``STEP_OUTPUTS``)."""


@dataclass(frozen=True)
class RhsConstants:
    """The constants of eqs. (1)-(4) and of the actuator that the right-hand side reads.

    Parameters
    ----------
    wheel_radius : float
        r, m.
    static_load : float
        Q_g M g, N.
    lift_load : float
        Q_g K_P, N s^2/m^2 (F_z = Q_g M g - Q_g K_P v^2).
    drag_coefficient : float
        K_D, N s^2/m^2.
    time_constant : float
        Actuator lag tau, s.
    rate_limit : float
        Actuator slew limit R, N m/s.
    stiffness_gain : float
        r^2 dt / (J stiffness_step), s/kg: rho dt / stiffness_step = gain F_z |d mu / d lambda| / v.
    max_substeps : int
        Cap on the sub-steps of one step.
    """

    wheel_radius: float
    static_load: float
    lift_load: float
    drag_coefficient: float
    time_constant: float
    rate_limit: float
    stiffness_gain: float
    max_substeps: int


@dataclass(frozen=True)
class Integrator:
    """The compiled right-hand side of one pair of friction laws.

    Attributes
    ----------
    step : callable
        ``step(state, angles, cl, cr, n, sub)``: ``n`` RK4 sub-steps from ``state`` = (x, v, w_L, w_R,
        T_L, T_R, F_x,L, F_x,R, v^2) (the forces evaluated there) and the wheel angles under the
        held, saturated command (``cl``, ``cr``), N m; ``sub`` = :func:`substep_constants`. Returns
        ``STEP_OUTPUTS``, or None if the roll diverged (the arithmetic overflowed, or a state that is
        not finite or a speed <= 0).
    step_symmetric : callable or None
        ``step_symmetric(state, angles, c, n, sub)``, the same for two wheels in the same state
        under the same command: the left wheel integrated for both (same arithmetic, same bits).
        None when the two laws differ.
    evaluate : callable
        ``evaluate(v, wl, wr)``: the right-hand side at one point, ``EVALUATE_OUTPUTS``.
    source : str
        The generated code.
    """

    step: Callable[..., tuple[float, ...] | None]
    step_symmetric: Callable[..., tuple[float, ...] | None] | None
    evaluate: Callable[[float, float, float], tuple[float, ...]]
    source: str


def substep_constants(dt: float, n: int, time_constant: float, inertia: float, mass: float) -> tuple[float, ...]:
    """The constants of ``n`` sub-steps of h = dt / n (s), in the order the integrator unpacks them.

    h, h/2, h/6; the actuator decays exp(-h/(2 tau)), exp(-h/tau); h/J, h/(2J), h/(6J) (for J dw/dt)
    and -h/M, -h/(2M), -h/(6M) (for -M dv/dt): 1/J and -1/M folded into the step sizes.
    """
    inv_j, neg_inv_mass = 1.0 / inertia, -1.0 / mass
    h = dt / n
    h2, h6 = h / 2.0, h / 6.0
    return (h, h2, h6, math.exp(-h / (2.0 * time_constant)), math.exp(-h / time_constant),
            h * inv_j, h2 * inv_j, h6 * inv_j, h * neg_inv_mass, h2 * neg_inv_mass, h6 * neg_inv_mass)  # fmt: skip


# The right-hand side, one function per equation; w is the wheel, "l" or "r".


def _load(v: str) -> list[str]:
    """Eq. (3) at speed ``v``: F_z = max(0, Q_g M g - Q_g K_P v^2), v^2 (for the drag) and r / v (for the slips)."""
    return [f"vv = {v} * {v}", "fz = load_static - load_lift * vv", "if fz < 0.0:", "    fz = 0.0", f"ratio = r / {v}"]


def _tire(w: str, rate: str, friction: list[str]) -> list[str]:
    """Eq. (2): slip lambda = 1 - w r / v of wheel ``w`` at wheel rate ``rate``, mu(lambda) and F_x = mu F_z."""
    return [f"s{w} = 1.0 - {rate} * ratio", *friction, f"f{w} = m{w} * fz"]


def _wheel_torque(w: str, out: str, rate: str, torque: str) -> list[str]:
    """Eq. (1), wheel: J dw/dt = r F_x - T_b, held >= 0 at w <= 0 (a brake cannot drive a wheel backwards)."""
    return [f"{out} = r * f{w} - {torque}", f"if {rate} <= 0.0 and {out} < 0.0:", f"    {out} = 0.0"]


def _retarding(out: str, wheels: str) -> list[str]:
    """Eq. (1), aircraft: -M dv/dt = F_x,L + F_x,R + K_D v^2 (one wheel's force twice when symmetric)."""
    left, right = ("fl", "fr") if wheels == "lr" else ("fl", "fl")
    return [f"{out} = {left} + {right} + k_drag * vv"]


def _actuator(w: str) -> list[str]:
    """The actuator output at t + h/2 and t + h: inside the band a plain lag, else ``lag_response`` (the ramp)."""
    return [
        f"e = c{w} - t{w}",
        "if e >= nband and e <= band:",
        f"    t{w}h, t{w}1 = c{w} - e * decay_half, c{w} - e * decay_full",
        "else:",
        f"    t{w}h = lag_response(t{w}, c{w}, h2, decay_half, tau, rate)",
        f"    t{w}1 = lag_response(t{w}, c{w}, h, decay_full, tau, rate)",
    ]


def _evaluation(v: str, stage: str, wheels: str, mu: dict[str, list[str]]) -> list[str]:
    """The tire forces at speed ``v`` and wheel rates w{w}{stage}."""
    lines = _load(v)
    for w in wheels:
        lines += _tire(w, f"w{w}{stage}", mu[w])
    return lines


def _substep(wheels: str, mu: dict[str, list[str]], track_angles: bool) -> list[str]:
    """One classical RK4 sub-step of the held command; stage 1 from the forces evaluated at its start."""
    lines: list[str] = []
    for w in wheels:
        lines += _actuator(w)
    for w in wheels:
        lines += _wheel_torque(w, f"q1{w}", f"w{w}", f"t{w}")
    lines += _retarding("p1", wheels)
    # Stages 2 and 3 at the half step along the previous stage, torques at t + h/2; 4 at the full step.
    for stage, (hv, hw, torque) in ((2, ("h2m", "h2j", "h")), (3, ("h2m", "h2j", "h")), (4, ("hm", "hj", "1"))):
        lines.append(f"v{stage} = v + {hv} * p{stage - 1}")
        lines += [f"w{w}{stage} = w{w} + {hw} * q{stage - 1}{w}" for w in wheels]
        lines += _evaluation(f"v{stage}", str(stage), wheels, mu)
        for w in wheels:
            lines += _wheel_torque(w, f"q{stage}{w}", f"w{w}{stage}", f"t{w}{torque}")
        lines += _retarding(f"p{stage}", wheels)
    lines.append("x += h6 * (v + 2.0 * (v2 + v3) + v4)")
    if track_angles:
        lines += [f"a{w} += h6 * (w{w} + 2.0 * (w{w}2 + w{w}3) + w{w}4)" for w in wheels]
    lines.append("v += h6m * (p1 + 2.0 * (p2 + p3) + p4)")
    lines += [f"w{w} += h6j * (q1{w} + 2.0 * (q2{w} + q3{w}) + q4{w})" for w in wheels]
    # A stage may overshoot a stopping wheel slightly below zero; the brake holds it at 0.
    for w in wheels:
        lines += [f"if w{w} < 0.0:", f"    w{w} = 0.0", f"t{w} = t{w}1"]
    # The forces at the new state: stage 1 of the next sub-step, and the step's outputs after the last.
    return lines + _evaluation("v", "", wheels, mu)


def _substep_count(wheels: str, slope: dict[str, list[str]]) -> list[str]:
    """The sub-steps n of the next step: rho dt / n <= stiffness_step (rho from the evaluation at its start)."""
    lines = [line for w in wheels for line in slope[w]]
    steepest = "(slope_l if slope_l >= slope_r else slope_r)" if wheels == "lr" else "slope_l"
    # ceil(stiff) <= 1 exactly when stiff <= 1: the usual case skips the ceil.
    return lines + [
        f"stiff = stiffness_gain * fz * {steepest} / v",
        "if stiff <= 1.0:",
        "    n = 1",
        "else:",
        "    n = ceil(stiff)",
        "    if n > max_substeps:",
        "        n = max_substeps",
    ]


def _indent(lines: list[str], depth: int) -> list[str]:
    return [" " * (4 * depth) + line for line in lines]


def _bound(names: list[str]) -> str:
    # Defaults, not closure cells: the constants are then plain locals of the generated functions,
    # the fastest names to read in CPython; a call copies them from the defaults.
    return ", ".join(f"{name}={name}" for name in names)


def _step_function(name: str, wheels: str, mu: dict[str, list[str]], slope: dict[str, list[str]],
                   track_angles: bool, constants: list[str]) -> list[str]:  # fmt: skip
    """``name(state, angles, cl, cr, n, sub)`` (``cl`` only when one wheel stands for both)."""
    commands = "cl, cr" if wheels == "lr" else "cl"
    body = [
        "h, h2, h6, decay_half, decay_full, hj, h2j, h6j, hm, h2m, h6m = sub",
        "x, v, wl, wr, tl, tr, fl, fr, vv = state",
        "al, ar = angles",
        "try:",
        "    while n:",
        "        n -= 1",
        *_indent(_substep(wheels, mu, track_angles), 2),
        "except (ZeroDivisionError, OverflowError):",
        "    return None",
    ]
    if wheels == "l":
        body.append("wr, tr, fr, sr, mr, ar = wl, tl, fl, sl, ml, al")
    # Finite (NaN fails every comparison) and still rolling.
    body.append("total = x + v + wl + wr + (al + ar)" if track_angles else "total = x + v + wl + wr")
    body += ["if not (v > 0.0 and total > -inf and total < inf):", "    return None"]
    body += _substep_count(wheels, slope)
    body.append(f"return ({', '.join(STEP_OUTPUTS)})")
    return [f"def {name}(state, angles, {commands}, n, sub, {_bound(constants)}):", *_indent(body, 1)]


def _law_names(w: str, form: ScalarSource | None) -> list[str]:
    """Names of wheel ``w``'s law in the generated code: its functions when called, else its coefficients."""
    return [f"mu_{w}", f"abs_slope_{w}"] if form is None else [f"{c}_{w}" for c in form.coefficients]


@functools.cache
def _factory(names: tuple[str, ...], forms: tuple[ScalarSource | None, ScalarSource | None], symmetric: bool,
             track_angles: bool) -> tuple[Callable[..., tuple], str]:  # fmt: skip
    """Compile the integrator of two laws' scalar forms (None: the law is called).

    Returns ``make(**constants) -> (step, step_symmetric, evaluate)`` and its source; ``make`` takes
    the constants ``names`` (which the generated code reads) and each wheel's ``_law_names``.
    """
    mu: dict[str, list[str]] = {}
    slope: dict[str, list[str]] = {}
    bound = list(names)
    for w, form in zip("lr", forms, strict=True):
        if form is None:
            mu[w], slope[w] = [f"m{w} = mu_{w}(s{w})"], [f"slope_{w} = abs_slope_{w}(s{w})"]
        else:
            fill = {"lam": f"s{w}", "mu": f"m{w}", "slope": f"slope_{w}", "aux": f"e{w}"}
            fill |= {c: f"{c}_{w}" for c in form.coefficients}
            mu[w], slope[w] = form.mu.format(**fill).splitlines(), form.abs_slope.format(**fill).splitlines()
        bound += _law_names(w, form)
    functions = _step_function("step", "lr", mu, slope, track_angles, bound)
    if symmetric:
        functions += _step_function("step_symmetric", "l", mu, slope, track_angles, bound)
    functions += [
        f"def evaluate(v, wl, wr, {_bound(bound)}):",
        *_indent(_evaluation("v", "", "lr", mu) + _substep_count("lr", slope), 1),
        f"    return {', '.join(EVALUATE_OUTPUTS)}",
    ]
    returned = ", ".join(("step", "step_symmetric" if symmetric else "None", "evaluate"))
    lines = [f"def make({', '.join(bound)}):", *_indent(functions, 1), f"    return {returned}", ""]
    source = "\n".join(lines)
    filename = f"<plant_rhs {next(_NAMES)}>"
    linecache.cache[filename] = (len(source), None, [line + "\n" for line in lines], filename)
    namespace: dict = {}
    exec(compile(source, filename, "exec"), namespace)
    return namespace["make"], source


def compile_rhs(
    laws: tuple[FrictionLaw, FrictionLaw], constants: RhsConstants, inline: bool, track_angles: bool
) -> Integrator:
    """The integrator of a wheel pair on friction laws ``laws``.

    Parameters
    ----------
    laws : tuple of FrictionLaw
        The left and the right wheel's law.
    constants : RhsConstants
        Aircraft and actuator constants.
    inline : bool
        Write a law that offers ``scalar_source()`` inline; False calls every law's ``scalar_functions``.
    track_angles : bool
        Integrate the wheel angles (for the encoder); else they are returned unchanged.
    """
    c = constants
    band = c.rate_limit * c.time_constant
    # The names the generated code reads (the actuator's lag band is -R tau <= c - T <= R tau).
    constants_by_name = {
        "tau": c.time_constant,
        "rate": c.rate_limit,
        "band": band,
        "nband": -band,
        "r": c.wheel_radius,
        "load_static": c.static_load,
        "load_lift": c.lift_load,
        "k_drag": c.drag_coefficient,
        "stiffness_gain": c.stiffness_gain,
        "max_substeps": c.max_substeps,
        "lag_response": lag_response,
        "exp": math.exp,
        "ceil": math.ceil,
        "inf": math.inf,
    }
    bound = dict(constants_by_name)
    forms: list[ScalarSource | None] = []
    for w, law in zip("lr", laws, strict=True):
        scalar_source = getattr(law, "scalar_source", None) if inline else None
        form, coefficients = scalar_source() if scalar_source is not None else (None, law.scalar_functions())
        bound |= zip(_law_names(w, form), coefficients, strict=True)
        forms.append(form)
    make, source = _factory(tuple(constants_by_name), (forms[0], forms[1]), laws[0] == laws[1], track_angles)
    step, step_symmetric, evaluate = make(**bound)
    return Integrator(step, step_symmetric, evaluate, source)

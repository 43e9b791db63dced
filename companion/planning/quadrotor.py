"""The Qball-X4's flat model (38)-(46) and its minimum-time plans (Sections 4.2-4.4, App. A-B).

Flat outputs (41): z, x, y, psi. Every axis of a move shares one normalised profile, so
one t_f serves the whole move; yaw is held at zero as in the paper (45)-(46).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cache
from math import sqrt

import numpy as np
from numpy.polynomial import polynomial as P

from companion.errors import InfeasibleError
from companion.model import ModelParams
from companion.planning import memo
from companion.planning.extrema import affine_map
from companion.planning.flat_lti import FlatLTI
from companion.planning.profile import A1_COEFFS, derivative_factors
from companion.state import (
    IDPH,
    IDPS,
    IDTH,
    IPH,
    IPS,
    ITH,
    IVX,
    IVY,
    IVZ,
    IX,
    IY,
    IZ,
    N_STATES,
    POSITION,
    VELOCITY,
)

# Appendix A: the extrema of u_i*(t) occur where the fifth derivative of (A.1) vanishes.
TAU_A5 = (0.5 * (1 - sqrt(3 / 7 - 2 / 35 * sqrt(30))), 0.5 * (1 + sqrt(3 / 7 - 2 / 35 * sqrt(30))))
TAU_A6 = (0.5 * (1 - sqrt(3 / 7 + 2 / 35 * sqrt(30))), 0.5 * (1 + sqrt(3 / 7 + 2 / 35 * sqrt(30))))
S4_COEFFS = P.polyder(np.array(A1_COEFFS), 4)
# s''''(tau) at the four extrema; (A.7)'s constants are these over 2 (c6, c7 up to sign).
S4_AT_EXTREMA = tuple(float(P.polyval(t, S4_COEFFS)) for t in TAU_A6[:1] + TAU_A5 + TAU_A6[1:])
# Appendix B: the pitch/roll extrema (B.2) and their value (B.3) per unit F*(t_f) / (g t_f^2).
TAU_B2 = (0.5 - sqrt(7) / 14, 0.5 + sqrt(7) / 14)
C_B3 = 1215 * sqrt(7) / 343


GRACE_MAX_TAU = 0.5  # a grace never covers more than half a plan


@dataclass(frozen=True)
class LinearModel:
    """(38)-(40): ``x' = A x + B u + Bg g`` with ``u = (u_z, u_theta, u_phi, u_psi)``."""

    A: np.ndarray
    B: np.ndarray
    Bg: np.ndarray
    Cf: np.ndarray


def linear_model(p: ModelParams) -> LinearModel:
    """The matrices of (39)-(40), which the paper's text lost, derived from (38)."""
    A = np.zeros((N_STATES, N_STATES))
    B = np.zeros((N_STATES, 4))
    for pos, vel in ((IX, IVX), (IY, IVY), (IZ, IVZ), (ITH, IDTH), (IPH, IDPH), (IPS, IDPS)):
        A[pos, vel] = 1.0
    A[IVX, ITH] = p.gravity_mps2  # x'' = g theta
    A[IVY, IPH] = -p.gravity_mps2  # y'' = -g phi
    B[IVZ, 0] = 1.0 / p.mass_kg  # z'' = u_z / m - g
    B[IDTH, 1] = 1.0 / p.inertia_pitch_kgm2
    B[IDPH, 2] = 1.0 / p.inertia_roll_kgm2
    B[IDPS, 3] = 1.0 / p.inertia_yaw_kgm2
    Bg = np.zeros(N_STATES)
    Bg[IVZ] = -1.0
    Cf = np.zeros((4, N_STATES))
    for row, col in enumerate((IZ, IX, IY, IPS)):  # (41): F = (z, x, y, psi)
        Cf[row, col] = 1.0
    return LinearModel(A, B, Bg, Cf)


def mixer(p: ModelParams) -> np.ndarray:
    """(37): ``(u_z, u_theta, u_phi, u_psi) = M @ pwm`` for normalised PWM per motor."""
    K, L, Kp = p.thrust_gain_n, p.arm_length_m, p.yaw_gain_m
    return K * np.array(
        [[1.0, 1.0, 1.0, 1.0], [L, -L, 0.0, 0.0], [0.0, 0.0, L, -L], [Kp, Kp, -Kp, -Kp]]
    )


def pwm_lti(p: ModelParams) -> FlatLTI:
    """(39) with the motors' PWM as inputs (``B M``), for the general Section 3 path."""
    m = linear_model(p)
    return FlatLTI(m.A, m.B @ mixer(p), m.Cf, m.Bg * p.gravity_mps2)


def reference_state(p: ModelParams, derivs: np.ndarray) -> np.ndarray:
    """Expected states (43) from flat-output derivatives.

    ``derivs`` has shape (5, 3): position, velocity, acceleration, jerk and snap of
    x, y, z (paper frame); yaw is zero.
    """
    g = p.gravity_mps2
    x = np.zeros(N_STATES)
    x[POSITION] = derivs[0]
    x[VELOCITY] = derivs[1]
    x[ITH], x[IDTH] = derivs[2, 0] / g, derivs[3, 0] / g
    x[IPH], x[IDPH] = -derivs[2, 1] / g, -derivs[3, 1] / g
    return x


def feedforward_wrench(p: ModelParams, derivs: np.ndarray) -> np.ndarray:
    """(44): ``u_z = m(z" + g)``, ``u_theta = J1 x(4)/g``, ``u_phi = -J2 y(4)/g``."""
    g = p.gravity_mps2
    return np.array(
        [
            p.mass_kg * (derivs[2, 2] + g),
            p.inertia_pitch_kgm2 * derivs[4, 0] / g,
            -p.inertia_roll_kgm2 * derivs[4, 1] / g,
            0.0,
        ]
    )


@dataclass(frozen=True)
class Limits:
    """Bounds of a plan: PWM range scaled by gamma (30) and rho (Section 3.4), angle bounds.

    With ``yaw_shift_max`` > 0 (``yaw_free``) the bounds are on what the motors can deliver
    of thrust, pitch and roll torque with yaw given up (the yaw-last allocation,
    ``companion/allocation.py``): the expected PWM at zero yaw torque may leave a motor's
    range as long as a shift ``c (1, 1, -1, -1)`` with ``|c| <= yaw_shift_max`` brings all
    four back. That holds exactly when each motor is within ``yaw_shift_max`` of its range
    and the :data:`YAW_PAIRS` sums and differences stay inside theirs. The bound on the
    shift bounds the yaw torque a plan leaves undelivered, and so how far it lets the
    vehicle yaw: ``4 K K_psi c / J3`` of yaw acceleration at most.

    ``pwm_reserve`` (normalised PWM per motor) is taken off each upper bound and left to
    the feedback: a plan under these limits promises its feed-forward stays that far
    below ``rho gamma_i u_max`` (SPEC 3.5, beyond the paper). With ``tilt`` the expected
    PWM includes the thrust lost to the tilt (:func:`expected_signals`). ``grace_s`` is
    for a plan that starts where the vehicle is, tilted past the angle bounds: it must
    bring the angles inside them within that time and keep them there. The PWM bounds
    hold from the first instant unless ``pwm_grace_s`` gives them a grace too (a start
    whose own PWM is already outside them, or no plan found without it): a grace on the
    PWM lets a plan ask any command at all while it lasts.
    """

    theta_max_rad: float
    phi_max_rad: float
    rho: float = 1.0
    gamma: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    pwm_reserve: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    tilt: bool = False  # count the thrust a tilt costs (36), not only the linear (38)
    grace_s: float = 0.0  # the angle bounds hold from this long after the start on
    pwm_grace_s: float = 0.0  # the PWM bounds (and the yaw pairs') hold from this long on
    yaw_shift_max: float = 0.0  # the yaw-last allocation's shift a plan may count on
    rho_pwm: tuple[float, float, float, float] | None = None  # rho per motor's PWM (None: rho)

    @property
    def yaw_free(self) -> bool:
        return self.yaw_shift_max > 0.0

    def pwm_hi(self, p: ModelParams) -> np.ndarray:
        return self.top(p) - np.asarray(self.pwm_reserve)

    def top(self, p: ModelParams) -> np.ndarray:
        """``rho gamma_i u_max`` per motor: the post-fault range (30) before the reserve."""
        rho = self.rho if self.rho_pwm is None else np.asarray(self.rho_pwm)
        return rho * np.asarray(self.gamma) * p.pwm_max_norm

    def pwm_lo(self, p: ModelParams) -> np.ndarray:
        return np.zeros(4)


# Yaw-free bounds: u + c (1, 1, -1, -1) fits [lo, hi] for some c exactly when every pair of
# the intervals c must lie in meets (intervals on a line: pairwise is enough). The pairs that
# are not trivially met: a motor of each yaw pair summed (u_i + u_j in [lo_i + lo_j,
# hi_i + hi_j]) and the two within a pair differenced (u_1 - u_2 in [lo_1 - hi_2, hi_1 - lo_2]).
YAW_PAIRS = ((0, 2, 1.0), (0, 3, 1.0), (1, 2, 1.0), (1, 3, 1.0), (0, 1, -1.0), (2, 3, -1.0))


def pair_bounds(hi: np.ndarray, lo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Upper and lower bounds of the :data:`YAW_PAIRS` rows from per-motor ``hi``, ``lo``."""
    upper = [hi[i] + s * (lo[j] if s < 0 else hi[j]) for i, j, s in YAW_PAIRS]
    lower = [lo[i] + s * (hi[j] if s < 0 else lo[j]) for i, j, s in YAW_PAIRS]
    return np.array(upper), np.array(lower)


def pair_rows(pwm: np.ndarray) -> np.ndarray:
    """The :data:`YAW_PAIRS` sums and differences of per-motor rows ``pwm`` (4, ...)."""
    return np.stack([pwm[i] + s * pwm[j] for i, j, s in YAW_PAIRS])


def pair_name(k: int) -> str:
    i, j, s = YAW_PAIRS[k]
    return f"motors {i + 1}{'+' if s > 0 else '-'}{j + 1}"


def reserve_share(p: ModelParams, limits: Limits, share: float) -> Limits:
    """``limits`` with ``share`` of each motor's post-fault range ``rho gamma_i u_max`` kept
    for the feedback, but never more than half of what the motor has above hover (so a
    motor that can still hold hover keeps room to plan with)."""
    hover = p.hover_pwm_norm
    top = limits.top(p)
    reserve = np.minimum(share * top, 0.5 * np.maximum(top - hover, 0.0))
    r = tuple(float(v) for v in reserve)
    return replace(limits, pwm_reserve=(r[0], r[1], r[2], r[3]))


def rho_for_hover(p: ModelParams, limits: Limits) -> Limits:
    """``limits`` with rho given up on the PWM bound of a motor it would leave unable to hold
    hover (``rho gamma_i u_max <= mg/(4K)``, while ``gamma_i u_max`` can): after a fault the
    safety factor would otherwise ground a vehicle that can still fly (SPEC 3.5, beyond the
    paper). Other motors and the angle bounds keep rho."""
    hover = p.hover_pwm_norm
    full = np.asarray(limits.gamma) * p.pwm_max_norm
    short = (limits.rho * full <= hover) & (full > hover)
    if not short.any():
        return limits
    rho = tuple(1.0 if s else limits.rho for s in short)
    return replace(limits, rho_pwm=(rho[0], rho[1], rho[2], rho[3]))


def check_hover_feasible(p: ModelParams, limits: Limits) -> None:
    """Raise if a motor's bound cannot even hold hover: ``rho gamma_i u_max <= mg/(4K)``."""
    hover = p.hover_pwm_norm
    for i, hi in enumerate(limits.pwm_hi(p)):
        if hi <= hover:
            raise InfeasibleError(
                f"motor {i + 1} with gamma={limits.gamma[i]:.3f} (loss {1 - limits.gamma[i]:.0%}) "
                f"and rho={_rho(limits, i):g}{_reserve_note(limits, i)} can deliver at most "
                f"{hi:.5f} of hover's {hover:.5f}: it cannot hold hover"
            )


def _rho(limits: Limits, motor: int) -> float:
    return limits.rho if limits.rho_pwm is None else limits.rho_pwm[motor]


def _reserve_note(limits: Limits, motor: int) -> str:
    r = limits.pwm_reserve[motor]
    return f" less a reserve of {r:.5f}" if r > 0.0 else ""


@dataclass(frozen=True)
class Candidate:
    """One lower bound on t_f from one constraint: (A.9) for a motor bound, (51) for an angle."""

    t_f_s: float
    constraint: str


def closed_form_candidates(
    p: ModelParams, delta_xyz: np.ndarray, limits: Limits
) -> list[Candidate]:
    """Every candidate of (A.9) (four extrema x two bounds x four motors) and of (51).

    Exact for moves at constant height (``delta_z == 0``), the paper's case, in any
    horizontal direction; x drives motors 1-2 and y motors 3-4 through (37).
    """
    check_hover_feasible(p, limits)
    dx, dy, _ = delta_xyz
    g, KL = p.gravity_mps2, p.thrust_gain_n * p.arm_length_m
    hover = p.hover_pwm_norm
    kx = p.inertia_pitch_kgm2 * dx / (2 * KL * g)
    ky = p.inertia_roll_kgm2 * dy / (2 * KL * g)
    gains = (kx, -kx, -ky, ky)  # (A.3): PWM_i = hover + gains[i] s''''(tau) / t_f^4
    hi, lo = limits.pwm_hi(p), limits.pwm_lo(p)
    out = []
    for i, k in enumerate(gains):
        for s4 in S4_AT_EXTREMA:
            v = k * s4
            if v > 0.0:
                out.append(Candidate((v / (hi[i] - hover)) ** 0.25, f"motor {i + 1} upper"))
            elif v < 0.0:
                out.append(Candidate((-v / (hover - lo[i])) ** 0.25, f"motor {i + 1} lower"))
    out.append(Candidate(sqrt(abs(C_B3 * dx / (g * limits.rho * limits.theta_max_rad))), "pitch"))
    out.append(Candidate(sqrt(abs(C_B3 * dy / (g * limits.rho * limits.phi_max_rad))), "roll"))
    return out


@dataclass(frozen=True)
class Signals:
    """Expected PWM per motor (4 rows) and pitch/roll, as polynomials in tau = t/t_f."""

    pwm: np.ndarray
    theta: np.ndarray
    phi: np.ndarray


@cache
def unmixer(p: ModelParams) -> np.ndarray:
    """The inverse of (37): PWM per motor from ``(u_z, u_theta, u_phi, u_psi)``."""
    return np.linalg.inv(mixer(p))


def expected_signals(
    p: ModelParams, coeffs: np.ndarray, duration_s: float, tilt: bool = False
) -> Signals:
    """(43)-(44) and the inverse of (37) along a trajectory ``coeffs`` (n, 3) in tau.

    With ``tilt`` the thrust is the one (36) needs to hold the vertical acceleration while
    tilted, ``u_z = m (z'' + g) / (cos theta cos phi)``, the secants to fourth order
    (:func:`_secant`; 6e-5 short of it at 17 deg of pitch) so that it stays a polynomial;
    the linear model (38) that the paper plans with takes ``cos = 1``.
    """
    g, T = p.gravity_mps2, duration_s
    n = coeffs.shape[0]
    acc = coeffs[2:] * (derivative_factors(n, 2) / T**2)[:, None]
    snap = coeffs[4:] * (derivative_factors(n, 4) / T**4)[:, None]
    thrust = p.mass_kg * acc[:, 2]
    thrust[0] += p.mass_kg * g
    theta, phi = acc[:, 0] / g, -acc[:, 1] / g
    if tilt:
        thrust = P.polymul(thrust, _secant(P.polyadd(P.polymul(theta, theta), P.polymul(phi, phi))))
    wrench = np.zeros((4, max(thrust.size, n - 2)))
    wrench[0, : thrust.size] = thrust
    wrench[1, : n - 4] = p.inertia_pitch_kgm2 / g * snap[:, 0]
    wrench[2, : n - 4] = -p.inertia_roll_kgm2 / g * snap[:, 1]
    width = wrench.shape[1]
    return Signals(unmixer(p) @ wrench, _pad(theta, width), _pad(phi, width))


def signal_rows(
    p: ModelParams, coeffs: np.ndarray, duration_s: float, limits: Limits
) -> np.ndarray:
    """Expected PWM 1-4, theta and phi (and with ``yaw_free`` the :data:`YAW_PAIRS`) as
    rows of polynomials over the part of the plan each bound applies to: ``tau`` in
    [tau0, 1] (:func:`row_graces`) re-expressed on [0, 1]. Read-only: in a decision they
    are kept for the same trajectory, duration and the parts of ``limits`` they depend on
    (its rounds probe the same durations under other bounds:
    :func:`~companion.planning.memo.remembering`)."""
    kept = memo.active()
    if kept is None:
        return _signal_rows(p, coeffs, duration_s, limits)
    c = np.asarray(coeffs, dtype=float)
    graces = (limits.grace_s, limits.pwm_grace_s)
    key = (p, c.shape, c.tobytes(), duration_s, limits.tilt, limits.yaw_free, graces)
    rows = kept.get("signal_rows", key)
    if rows is None:
        rows = _signal_rows(p, c, duration_s, limits)
        kept.put("signal_rows", key, rows)
    return rows


def _signal_rows(
    p: ModelParams, coeffs: np.ndarray, duration_s: float, limits: Limits
) -> np.ndarray:
    rows = stacked_rows(expected_signals(p, coeffs, duration_s, limits.tilt), limits.yaw_free)
    tau0 = row_graces(limits, duration_s, rows.shape[0])
    for t0 in sorted(set(tau0[tau0 > 0.0].tolist())):
        late = tau0 == t0
        rows[late] = rows[late] @ affine_map(rows.shape[1], t0)
    rows.flags.writeable = False
    return rows


def stacked_rows(sig: Signals, yaw_free: bool) -> np.ndarray:
    """Expected PWM 1-4, theta and phi (and with ``yaw_free`` the :data:`YAW_PAIRS`) as one
    array of rows, over the whole plan."""
    rows = np.vstack([sig.pwm, sig.theta, sig.phi])
    if yaw_free:  # rows 6-11: the yaw pairs' sums and differences
        rows = np.vstack([rows, pair_rows(sig.pwm)])
    return rows


def row_graces(limits: Limits, duration_s: float, n_rows: int) -> np.ndarray:
    """Per signal row, the share of a plan of ``duration_s`` its grace covers (at most
    half): ``grace_s`` for theta and phi (rows 4, 5), ``pwm_grace_s`` for the others."""
    tau0 = np.full(n_rows, _grace_tau(limits.pwm_grace_s, duration_s))
    tau0[4:6] = _grace_tau(limits.grace_s, duration_s)
    return tau0


def _grace_tau(grace_s: float, duration_s: float) -> float:
    return min(grace_s / duration_s, GRACE_MAX_TAU) if duration_s > 0.0 else 0.0


def _secant(s2: np.ndarray) -> np.ndarray:
    """``1 + s2/2 + 5 s2^2/24`` for ``s2 = theta^2 + phi^2``: ``sec theta sec phi`` to fourth
    order (its cross term ``theta^2 phi^2 / 4`` taken as ``5/12``, on the safe side)."""
    return P.polyadd(P.polyadd([1.0], 0.5 * s2), 5.0 / 24.0 * P.polymul(s2, s2))


def _pad(c: np.ndarray, width: int) -> np.ndarray:
    out = np.zeros(width)
    out[: c.size] = c
    return out

"""The least-snap stop (SPEC 3.5): boundary conditions, least snap, and its bounds checked
on a dense grid by an independent evaluation (derivatives -> (43)-(44) -> inverse (37))."""

from dataclasses import replace
from math import cos, radians

import numpy as np
import pytest
from scipy.optimize import linprog

from companion.allocation import YAW_DIRECTION
from companion.errors import InfeasibleError
from companion.model import ModelParams
from companion.planning.quadrotor import Limits, expected_signals, reserve_share, unmixer
from companion.planning.stop import plan_stop, stop_coeffs
from companion.planning.trajectory import Trajectory

P = ModelParams(mass_kg=1.6)
POST = replace(
    reserve_share(P, Limits(radians(15), radians(15), 1.0, (1.0, 0.7, 1.0, 1.0)), 0.03),
    tilt=True,
)


def start(theta_deg: float, theta_dot: float, vx: float, vz: float) -> np.ndarray:
    d = np.zeros((5, 3))
    d[0] = (-1.0, 0.02, 0.45)
    d[1] = (vx, 0.05, vz)
    d[2, 0] = P.gravity_mps2 * radians(theta_deg)
    d[3, 0] = P.gravity_mps2 * theta_dot
    return d


def grid_pwm_and_pitch(traj, n: int = 4001) -> tuple[np.ndarray, np.ndarray]:
    """PWM (n, 4) and pitch (n,) from the sampled derivatives, thrust with the exact cosines."""
    g = P.gravity_mps2
    pwm, pitch = [], []
    for t in np.linspace(traj.t0_s, traj.t_end_s, n):
        d = traj.derivs(t)
        theta, phi = d[2, 0] / g, -d[2, 1] / g
        wrench = np.array(
            [
                P.mass_kg * (d[2, 2] + g) / (cos(theta) * cos(phi)),
                P.inertia_pitch_kgm2 * d[4, 0] / g,
                -P.inertia_roll_kgm2 * d[4, 1] / g,
                0.0,
            ]
        )
        pwm.append(unmixer(P) @ wrench)
        pitch.append(theta)
    return np.array(pwm), np.array(pitch)


@pytest.mark.parametrize(
    "theta_deg, theta_dot, vx, vz",
    [(8.0, 0.0, -1.0, 0.0), (12.0, -0.3, -0.8, -0.1), (0.0, 0.0, 0.6, 0.0)],
)
def test_stop_comes_to_rest_inside_the_bounds(
    theta_deg: float, theta_dot: float, vx: float, vz: float
) -> None:
    d0 = start(theta_deg, theta_dot, vx, vz)
    plan = plan_stop(P, 3.0, d0, POST)
    traj = plan.trajectory
    np.testing.assert_allclose(traj.derivs(3.0)[:4], d0[:4], atol=1e-9)
    end = traj.derivs(traj.t_end_s)
    np.testing.assert_allclose(end[1:], 0.0, atol=1e-9)
    pwm, pitch = grid_pwm_and_pitch(traj)
    hi = POST.pwm_hi(P)
    # Fourth-order secants are a hair short of the exact ones: 1e-6 of PWM at these angles.
    assert np.all(pwm <= hi + 2e-6), (pwm.max(axis=0), hi)
    assert np.all(pwm >= -1e-9)
    assert np.max(np.abs(pitch)) <= radians(max(15.0, theta_deg)) + 1e-6
    binding = min(plan.certificate.margins.values())
    assert binding == pytest.approx(0.0, abs=1e-5)  # shortest: something binds


def test_rest_point_has_the_least_snap() -> None:
    d0 = start(10.0, -0.2, -1.0, 0.0)
    T = 1.5
    best = stop_coeffs(d0, T)

    def snap_energy(c: np.ndarray) -> float:
        tau = np.linspace(0.0, 1.0, 20001)
        s4 = np.array(
            [
                np.polynomial.polynomial.polyval(tau, np.polynomial.polynomial.polyder(c[:, k], 4))
                for k in range(3)
            ]
        )
        return float(np.trapezoid(s4**2, tau, axis=1).sum())

    shape = np.zeros_like(best)
    shape[5:, 0] = (126.0, -420.0, 540.0, -315.0, 70.0)  # (A.1): moves only the rest point in x
    e0 = snap_energy(best)
    for eps in (-0.05, 0.05):
        assert snap_energy(best + eps * shape) > e0


def test_start_tilted_beyond_the_bound_widens_it_to_the_start() -> None:
    d0 = start(17.0, 0.0, -0.9, 0.0)
    plan = plan_stop(P, 0.0, d0, replace(POST, tilt=False, pwm_reserve=(0.0,) * 4))
    assert plan.certificate.theta_max_deg == pytest.approx(17.0, rel=1e-5)
    assert plan.certificate.peak_pitch_deg <= 17.0 * (1 + 1e-5)


def test_tilt_thrust_matches_the_exact_secant() -> None:
    d0 = start(12.0, -0.3, -0.8, -0.1)
    c = stop_coeffs(d0, 1.2)
    sig = expected_signals(P, c, 1.2, tilt=True)
    pwm, _ = grid_pwm_and_pitch(Trajectory(0.0, 1.2, c), 201)
    tau = np.linspace(0.0, 1.0, 201)
    poly = np.array([np.polynomial.polynomial.polyval(tau, row) for row in sig.pwm]).T
    np.testing.assert_allclose(poly, pwm, atol=1e-6)
    flat = expected_signals(P, c, 1.2, tilt=False)
    assert np.polynomial.polynomial.polyval(0.0, sig.pwm[0]) > np.polynomial.polynomial.polyval(
        0.0, flat.pwm[0]
    )  # a tilted start costs thrust that (38) does not see


def test_a_stop_no_per_motor_bound_allows_is_found_with_yaw_given_up() -> None:
    """Pitched 17.3 deg and still pitching up at t_r (the paper-lab case): motor 2 cannot
    both hold the tilted thrust and level the vehicle; with the yaw-last allocation's shift
    (up to 0.002) a stop exists, and at every instant of a dense grid some shift within
    that bound puts all four motors inside their ranges (an LP for each sample)."""
    d0 = start(17.3, 0.3, -0.8, -0.14)
    per_motor = replace(POST, grace_s=0.2)
    with pytest.raises(InfeasibleError):
        plan_stop(P, 3.0, d0, per_motor)
    c_max = 0.002
    plan = plan_stop(P, 3.0, d0, replace(per_motor, yaw_shift_max=c_max))
    traj = plan.trajectory
    np.testing.assert_allclose(traj.derivs(traj.t_end_s)[1:], 0.0, atol=1e-9)
    assert plan.certificate.yaw_shift_max == c_max
    assert plan.certificate.grace_s == 0.2 and plan.certificate.pwm_grace_s == 0.0
    pwm, _ = grid_pwm_and_pitch(traj, 801)  # every sample: the PWM bounds have no grace
    assert all(_fits_with_shift(u, c_max) for u in pwm)
    assert np.max(pwm[:, 1]) > POST.pwm_hi(P)[1] + SECANTS  # it does count on the shift


def test_the_grace_is_for_the_angles_the_pwm_bounds_hold_from_the_first_instant() -> None:
    """The paper-lab state at t_r with a yaw shift of 0.0015: with the angles' grace alone
    no stop fits; a grace on the PWM too lets one ask more of the motors than a shift can
    give, but only while that grace lasts (what the decision falls back on when nothing
    else fits)."""
    d0 = start(17.3, 0.3, -0.8, -0.14)
    c_max = 0.0015
    angles_only = replace(POST, grace_s=0.2, yaw_shift_max=c_max)
    with pytest.raises(InfeasibleError):
        plan_stop(P, 3.0, d0, angles_only)
    plan = plan_stop(P, 3.0, d0, replace(angles_only, pwm_grace_s=0.2))
    assert plan.certificate.pwm_grace_s == 0.2
    traj = plan.trajectory
    t = np.linspace(traj.t0_s, traj.t_end_s, 801)
    pwm, _ = grid_pwm_and_pitch(traj, 801)
    fits = np.array([_fits_with_shift(u, c_max) for u in pwm])
    late = t >= traj.t0_s + 0.2
    assert fits[late].all() and not fits[~late].all()


# The planner's secants to fourth order are 5.6e-6 short of the exact cosines on motor 2
# at 20 deg of pitch (2e-6 at 17 deg).
SECANTS = 1e-5


def _fits_with_shift(u: np.ndarray, c_max: float) -> bool:
    """An LP (scipy's HiGHS): some shift within ``c_max`` puts all four inside POST."""
    hi, lo = POST.pwm_hi(P) + SECANTS, POST.pwm_lo(P) - 1e-9
    n = YAW_DIRECTION
    res = linprog(
        [0.0],
        A_ub=np.r_[n, -n][:, None],
        b_ub=np.r_[hi - u, u - lo],
        bounds=[(-c_max, c_max)],
        method="highs",
    )
    return bool(res.status == 0)

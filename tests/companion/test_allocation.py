"""The yaw-last allocation and the planner's yaw-free bounds (SPEC 3.5, beyond the paper):
the allocation keeps thrust, pitch and roll and gives up yaw, then thrust; the bounds'
pair rows say exactly when the yaw shift is enough, checked against a linear program
(scipy's HiGHS); the heading frame the LQR then works in, and the integrators' anti-windup
for what the allocation gives up."""

from dataclasses import replace
from math import radians

import numpy as np
import pytest
from scipy.optimize import linprog

from companion.allocation import YAW_DIRECTION, allocate, ceiling, shift_window
from companion.control import LqrController, LqrGains
from companion.errors import InfeasibleError
from companion.heading import to_heading_frame
from companion.model import ModelParams
from companion.planning.planner import _Bounds, _check_start
from companion.planning.quadrotor import YAW_PAIRS, Limits, linear_model, mixer, reserve_share
from companion.state import IPS, IX, IY, IZ

P = ModelParams(mass_kg=1.6)
GAMMA = np.array([1.0, 0.7, 1.0, 1.0])
TOP = ceiling(P.pwm_max_norm)


def test_commands_that_fit_are_left_alone() -> None:
    u = np.array([0.030, 0.031, 0.029, 0.030])
    out = allocate(u, GAMMA, TOP)
    assert out.yaw_shift == 0.0
    np.testing.assert_array_equal(out.pwm_nom, u)


def test_a_motor_over_its_ceiling_is_brought_to_it_by_yaw_alone() -> None:
    u = np.array([0.0330, 0.0350, 0.0300, 0.0310])  # motor 2 would be sent 0.05
    out = allocate(u, GAMMA, TOP)
    sent = out.pwm_nom / GAMMA
    assert sent[1] == pytest.approx(TOP, abs=1e-15)
    assert np.all(sent <= TOP + 1e-15) and np.all(sent >= 0.0)
    before, after = mixer(P) @ u, mixer(P) @ out.pwm_nom
    np.testing.assert_allclose(after[:3], before[:3], rtol=0, atol=1e-12)  # thrust, pitch, roll
    assert after[3] < before[3]  # the yaw torque is what was given up
    assert out.yaw_shift == pytest.approx(TOP * 0.7 - 0.035)


def test_when_no_shift_fits_thrust_is_given_up_and_the_attitude_kept() -> None:
    u = np.array([0.048, 0.040, 0.049, 0.049])  # more thrust than the motors have
    out = allocate(u, GAMMA, TOP)
    sent = out.pwm_nom / GAMMA
    assert sent.max() == pytest.approx(TOP, abs=1e-15) and np.all(sent >= 0.0)
    before, after = mixer(P) @ u, mixer(P) @ out.pwm_nom
    # The yaw shift balances the excess between the pairs (the yaw torque it leaves is the
    # one the balance needs); the collective then lowers all four by the same amount.
    shifted = u + out.yaw_shift * YAW_DIRECTION
    np.testing.assert_allclose(out.pwm_nom, shifted - out.thrust_shift, rtol=0, atol=1e-15)
    np.testing.assert_allclose(after[1:3], before[1:3], rtol=0, atol=1e-12)  # pitch, roll
    assert out.thrust_shift > 0.0
    assert after[0] == pytest.approx(before[0] - 4 * P.thrust_gain_n * out.thrust_shift)


def test_thrust_is_given_up_only_for_what_the_yaw_shift_left() -> None:
    """Random commands: the shift is taken first; the collective only if a command is still
    above the ceiling, and then exactly enough to bring the highest to it."""
    rng = np.random.default_rng(3)
    lowered = 0
    for _ in range(2000):
        u = rng.uniform(0.0, 0.05, 4)
        lo, hi = sorted(rng.uniform(-0.01, 0.01, 2))
        out = allocate(u, GAMMA, TOP, lo, hi)
        shifted = u + out.yaw_shift * YAW_DIRECTION
        excess = float(np.max(shifted - GAMMA * TOP))
        assert out.thrust_shift == pytest.approx(max(excess, 0.0), abs=1e-15)
        assert np.max(out.pwm_nom / GAMMA) <= TOP + 1e-15
        lowered += out.thrust_shift > 0.0
    assert 100 < lowered < 1900  # both outcomes were tried


def _lp_shift_exists(u: np.ndarray, hi: np.ndarray, lo: np.ndarray, c_max: float) -> bool:
    """An independent oracle: is there c with |c| <= c_max and lo <= u + c n <= hi?"""
    n = YAW_DIRECTION
    A = np.concatenate([n, -n])[:, None]
    b = np.concatenate([hi - u, u - lo])
    res = linprog([0.0], A_ub=A, b_ub=b, bounds=[(-c_max, c_max)], method="highs")
    return bool(res.status == 0)


def test_the_yaw_pairs_say_exactly_when_a_shift_fits() -> None:
    rng = np.random.default_rng(7)
    c_max = 0.002
    limits = Limits(radians(15), radians(15), 1.0, tuple(GAMMA), yaw_shift_max=c_max)
    bounds = _Bounds(P, limits)
    hi, lo = limits.pwm_hi(P), limits.pwm_lo(P)
    agree = fits = 0
    for _ in range(3000):
        u = rng.uniform(-0.004, 0.052, 4)
        rows = np.concatenate([u, [0.0, 0.0], [u[i] + s * u[j] for i, j, s in YAW_PAIRS]])
        value = bounds.SIGN * rows[bounds.ROW] - bounds.bound
        ok = bool(np.all(value[:-4] <= 1e-15))  # the PWM sides (the last four: angles)
        oracle = _lp_shift_exists(u, hi, lo, c_max)
        agree += ok == oracle
        fits += oracle
    assert agree == 3000 and 100 < fits < 2900  # both outcomes were tried


def test_yaw_is_not_given_up_beyond_its_limit() -> None:
    """Past the limit a shift may give up the yaw torque the command asks for, down to
    none, but never reverse it (which would turn the vehicle further out)."""
    limit = radians(45)
    level = np.full(4, 0.030)  # no yaw torque asked
    assert shift_window(0.2, -0.3, limit, level) == (-np.inf, np.inf)
    assert shift_window(-0.9, 0.0, limit, level) == (0.0, np.inf)
    assert shift_window(0.0, -0.9, limit, level) == (0.0, np.inf)  # turning too fast
    assert shift_window(0.9, 0.0, limit, level) == (-np.inf, 0.0)
    u = np.array([0.0330, 0.0350, 0.0300, 0.0310])  # positive yaw torque; fits with c < 0
    asked = float(YAW_DIRECTION @ u)
    low, high = shift_window(-0.9, 0.0, limit, u)  # turned past -45: bring it back
    assert high == np.inf and low == pytest.approx(-asked / 4.0)
    out = allocate(u, GAMMA, TOP, low, high)
    left = float(YAW_DIRECTION @ out.pwm_nom)
    assert 0.0 <= left < asked  # some of the torque back towards zero yaw is given up
    assert (out.pwm_nom / GAMMA)[1] == pytest.approx(TOP)  # and motor 2 fits
    # Past +45, a command that asks no yaw torque and fits only with a positive shift (which
    # would turn the vehicle further out) gets none: it saturates, as with (33).
    flat = np.array([-0.002, 0.032, 0.015, 0.015])
    assert float(YAW_DIRECTION @ flat) == pytest.approx(0.0, abs=1e-15)
    assert allocate(flat, GAMMA, TOP).yaw_shift > 0.0  # within the limit it would shift
    held = allocate(flat, GAMMA, TOP, *shift_window(0.9, 0.0, limit, flat))
    assert held.yaw_shift == 0.0 and held.pwm_nom[0] < 0.0
    # And where giving all of it up is not enough, the shift stops at no yaw torque and
    # the rest is taken off the thrust: motor 2 at its ceiling, still no yaw torque.
    big = np.array([0.0330, 0.0380, 0.0345, 0.0345])
    capped = allocate(big, GAMMA, TOP, *shift_window(-0.9, 0.0, limit, big))
    assert float(YAW_DIRECTION @ capped.pwm_nom) == pytest.approx(0.0, abs=1e-15)
    assert capped.thrust_shift > 0.0
    assert (capped.pwm_nom / GAMMA)[1] == pytest.approx(TOP, abs=1e-15)


def test_past_the_yaw_limit_a_plan_keeps_the_shift_it_counts_on() -> None:
    """Turned past the limit but slowly, a shift may turn the vehicle further out by the
    allowance (the plans' ``yaw_shift_max``); turning faster than the limit, by nothing."""
    limit, allowance = radians(90), 0.001
    level = np.full(4, 0.030)  # no yaw torque asked: cancel is 0
    assert shift_window(-1.7, 0.0, limit, level, allowance) == (-allowance, np.inf)
    assert shift_window(1.7, 0.0, limit, level, allowance) == (-np.inf, allowance)
    assert shift_window(-1.7, -1.7, limit, level, allowance) == (0.0, np.inf)  # spinning out
    assert shift_window(0.0, 1.7, limit, level, allowance) == (-np.inf, 0.0)
    assert shift_window(0.3, 0.2, limit, level, allowance) == (-np.inf, np.inf)
    u = np.array([0.0330, 0.0350, 0.0300, 0.0310])  # positive yaw torque asked
    cancel = -float(YAW_DIRECTION @ u) / 4.0
    assert shift_window(-1.7, 0.0, limit, u, allowance)[0] == pytest.approx(cancel - allowance)
    # A command that itself turns the vehicle further out (past -90: negative torque) keeps
    # it, and gets at most the allowance on top.
    out = np.array([0.0300, 0.0310, 0.0330, 0.0350])
    assert -float(YAW_DIRECTION @ out) / 4.0 > 0.0
    assert shift_window(-1.7, 0.0, limit, out, allowance)[0] == -allowance


def test_a_shift_that_just_fits_gives_up_no_thrust_to_rounding() -> None:
    """Losses over a half: the shift that brings a motor exactly to its bound can leave it
    1e-18 above (its command is over twice the bound); that is no thrust to give up."""
    rng = np.random.default_rng(11)
    tried = 0
    for _ in range(3000):
        g = np.array([rng.uniform(0.1, 0.45), 1.0, 1.0, 1.0])
        u = rng.uniform(0.0, 0.05, 4)
        fits = allocate(u, g, TOP, -np.inf, np.inf)
        shifted = u + fits.yaw_shift * YAW_DIRECTION
        if np.max(shifted / g) > TOP * (1 + 1e-9):
            continue  # no shift fits: thrust is given up for real
        tried += 1
        assert fits.thrust_shift == 0.0
    assert tried > 500


def test_the_heading_frame_turns_36_back_into_38() -> None:
    """(36) at small pitch and roll, yawed by psi: x'' = g (theta cos psi + phi sin psi),
    y'' = g (theta sin psi - phi cos psi). Turned by -psi, that is (38): (g theta, -g phi)."""
    g = 9.81
    for psi in (0.0, 0.4, -1.2, 2.5):
        theta, phi = 0.01, -0.02
        acc = g * np.array(
            [theta * np.cos(psi) + phi * np.sin(psi), theta * np.sin(psi) - phi * np.cos(psi)]
        )
        x = np.zeros(12)
        x[IPS] = psi
        d = np.zeros((5, 3))
        d[2, :2] = acc
        _, dh = to_heading_frame(x, d)
        np.testing.assert_allclose(dh[2, :2], [g * theta, -g * phi], atol=1e-12)
    x = np.arange(12.0)
    x[IPS] = 0.0
    xh, dh = to_heading_frame(x, np.ones((5, 3)))
    np.testing.assert_array_equal(xh, x)  # no yaw: nothing changes
    np.testing.assert_array_equal(dh, np.ones((5, 3)))


def test_the_yaw_integrator_holds_only_while_it_would_ask_for_what_is_given_up() -> None:
    gains = LqrGains(np.zeros((4, 12)), np.diag([1.0, 1.0, 1.0, 0.05]), linear_model(P).Cf)
    x = np.zeros(12)
    x[IPS] = -0.3  # yawed negative: the integrator would ask for positive yaw torque
    ctl = LqrController(P, gains)
    ctl.integrate(x, np.zeros(12), False, 0.005, yaw_given_up=0.01)  # positive torque given up
    assert ctl.xi[3] == 0.0
    ctl.integrate(x, np.zeros(12), False, 0.005, yaw_given_up=-0.01)  # the other way: unwinds
    assert ctl.xi[3] == pytest.approx(-0.3 * 0.005)
    ctl.integrate(x, np.zeros(12), False, 0.005)
    assert ctl.xi[3] == pytest.approx(-0.3 * 0.01)


def test_the_height_integrator_holds_only_while_it_would_ask_for_the_thrust_given_up() -> None:
    gains = LqrGains(np.zeros((4, 12)), np.diag([1.0, 1.0, 1.0, 0.05]), linear_model(P).Cf)
    x = np.zeros(12)
    x[IX], x[IY], x[IZ] = 0.2, -0.1, -0.4  # below the reference: the step asks more thrust
    ctl = LqrController(P, gains)
    ctl.integrate(x, np.zeros(12), False, 0.005, thrust_given_up=0.5)
    assert ctl.xi[0] == 0.0  # z holds
    np.testing.assert_allclose(ctl.xi[1:3], [0.2 * 0.005, -0.1 * 0.005])  # x, y integrate on
    x[IZ] = 0.4  # above it: the step asks for less thrust, and unwinds
    ctl.integrate(x, np.zeros(12), False, 0.005, thrust_given_up=0.5)
    assert ctl.xi[0] == pytest.approx(0.4 * 0.005)
    ctl.integrate(x, np.zeros(12), False, 0.005)
    assert ctl.xi[0] == pytest.approx(0.4 * 0.01)


def test_a_start_that_fits_only_with_the_shift_is_not_refused() -> None:
    """Pitched 20 deg, the tilted thrust needs 0.0348 of motor 2 (gamma 0.7), above its
    bound 0.0340 less the reserve but within the 0.002 shift: refused motor by motor,
    accepted with yaw free (a goal asked mid-move after a yaw-free re-plan)."""
    limits = replace(
        reserve_share(P, Limits(radians(25), radians(25), 1.0, tuple(GAMMA)), 0.03), tilt=True
    )
    d0 = np.zeros((5, 3))
    d0[0] = (0.0, 0.0, 0.5)
    d0[2, 0] = P.gravity_mps2 * radians(20)
    with pytest.raises(InfeasibleError, match="motor 2"):
        _check_start(P, limits, d0, _Bounds(P, limits))
    shifted = replace(limits, yaw_shift_max=0.002)
    _check_start(P, shifted, d0, _Bounds(P, shifted))

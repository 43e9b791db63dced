"""brent_root against scipy.optimize.brentq: the same evaluations and the same root, bit for bit."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from companion.planning.brent import brent_root

RTOL = 4 * np.finfo(float).eps


def _both(f, a: float, b: float, xtol: float) -> tuple[list[object], list[object]]:
    """The points each method evaluated, ending with its root (or that it did not converge:
    a triple root can take scipy past its 100 iterations)."""
    calls: tuple[list[object], list[object]] = ([], [])
    for seen, method in zip(calls, (brentq, brent_root), strict=True):

        def traced(x: float, seen: list[object] = seen) -> float:
            seen.append(x)
            return f(x)

        try:
            seen.append(method(traced, a, b, xtol=xtol, rtol=RTOL))
        except RuntimeError:
            seen.append("no convergence")
    return calls


@settings(max_examples=400, deadline=None)
@given(
    st.lists(st.floats(-3.0, 3.0), min_size=1, max_size=5),
    st.floats(0.01, 5.0),
    st.floats(0.01, 5.0),
    st.sampled_from([1e-12, 1e-9, 1e-4, 1e-2, 0.3]),
    st.sampled_from([1.0, 1e-170, 1e-300, 1e150]),
)
@example(  # a step just inside 3 |bisection| - tolerance: taken, not bisected
    [1.6925335244197885, -2.4093766660919247, -1.817927199816955, -0.16213101534580598],
    1.6925335244197885 - 0.7976563519457756,
    4.742270449656182 - 1.6925335244197885,
    0.3,
    1.0,
)
@example([0.46415888333178873] * 3, 0.46415888333178873, 0.53584111666821127, 1e-9, 1e-170)
def test_same_steps_as_scipy_on_polynomials(
    roots: list[float], left: float, right: float, xtol: float, scale: float
) -> None:
    """Scaled too: values so small that products of two underflow (a same-signed bracket
    must still be refused, a vanishing divisor bisect as scipy's C does)."""
    root = roots[0]
    a, b = root - left, root + right

    def f(x: float) -> float:
        return scale * math.prod(x - r for r in roots) + 0.0

    if math.copysign(1.0, f(a)) == math.copysign(1.0, f(b)):  # no bracket: both refuse
        for method in (brentq, brent_root):
            if f(a) != 0.0 and f(b) != 0.0:
                with pytest.raises(ValueError, match="different signs"):
                    method(f, a, b, xtol=xtol, rtol=RTOL)
        a = root
    ours, theirs = _both(f, a, b, xtol)
    assert ours == theirs


@settings(max_examples=200, deadline=None)
@given(st.floats(0.05, 20.0), st.floats(0.05, 3.0), st.floats(1.0, 4.0))
def test_same_steps_as_scipy_on_a_bound_excess(edge_s: float, scale: float, power: float):
    """The shape of a plan's worst excess: falling as t^-power through 0 at the edge."""

    def f(t: float) -> float:
        return scale * ((edge_s / t) ** power - 1.0)

    ours, theirs = _both(f, edge_s / 3.0, edge_s * 1.7, 1e-4)
    assert ours == theirs
    assert abs(float(ours[-1]) - edge_s) < 1e-4


def test_tolerances_scipy_refuses_are_refused() -> None:
    for xtol, rtol in ((0.0, RTOL), (-1.0, RTOL), (1e-9, RTOL / 2)):
        for method in (brentq, brent_root):
            with pytest.raises(ValueError):
                method(lambda x: x - 0.5, 0.0, 1.0, xtol=xtol, rtol=rtol)


def test_bad_brackets_are_refused():
    with pytest.raises(ValueError, match="different signs"):
        brent_root(lambda x: x * x + 1.0, -1.0, 1.0, 1e-9, RTOL)
    with pytest.raises(ValueError, match="different signs"):  # 1e-340: the product underflows
        brent_root(lambda x: 1e-170 * (1.0 + x), 0.0, 1.0, 1e-9, RTOL)
    with pytest.raises(ValueError, match="NaN"):
        brent_root(lambda x: math.nan if x > 0.5 else x - 0.7, 0.0, 1.0, 1e-9, RTOL)
    assert brent_root(lambda x: x, 0.0, 1.0, 1e-9, RTOL) == 0.0


def test_a_stop_is_planned_without_importing_scipy_optimize() -> None:
    """A stop's search brackets its edge (Brent's method): scipy.optimize, 0.15 s to
    import, must not be what a flight's first decision waits for."""
    code = (
        "import sys; from math import radians; import numpy as np\n"
        "from companion.model import ModelParams\n"
        "from companion.planning.quadrotor import Limits\n"
        "from companion.planning.stop import plan_stop\n"
        "d = np.zeros((5, 3)); d[1, 0] = 0.8\n"
        "plan = plan_stop(ModelParams(), 0.0, d, Limits(radians(15), radians(15)))\n"
        "print(plan.trajectory.duration_s > 0, 'scipy.optimize' in sys.modules)\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.stdout.split() == ["True", "False"], run.stderr

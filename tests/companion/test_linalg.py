"""numpy.linalg's gufuncs straight (companion/linalg.py): numpy's results bit for bit."""

import numpy as np
import pytest

from companion.linalg import eigenvalues, inverse


def test_the_inverse_is_numpys_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    for _ in range(500):
        a = rng.standard_normal((6, 6)) * rng.uniform(1e-4, 1e2)
        s = a @ a.T + np.diag(rng.uniform(1e-8, 1.0, 6))
        assert inverse(s).tobytes() == np.linalg.inv(s).tobytes()


def test_a_singular_matrix_raises_as_numpys_does() -> None:
    with pytest.warns(RuntimeWarning), pytest.raises(np.linalg.LinAlgError, match="Singular"):
        inverse(np.zeros((6, 6)))
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.inv(np.zeros((6, 6)))


@pytest.mark.parametrize("m", [1, 2, 6, 34])
def test_the_eigenvalues_are_numpys_bit_for_bit(m: int) -> None:
    """Stacks of companion matrices, as the planner's extrema build them (roots real,
    complex, repeated), and dense ones."""
    rng = np.random.default_rng(m)
    for k in range(200):
        rows = int(rng.integers(1, 13))
        a = np.zeros((rows, m, m))
        a[:, np.arange(1, m), np.arange(m - 1)] = 1.0
        a[:, :, -1] = rng.standard_normal((rows, m)) * 10.0 ** rng.uniform(-8, 8)
        if k % 4 == 0:
            a = rng.standard_normal((rows, m, m))
        if k % 7 == 0:
            a[:, :, -1] = 0.0  # roots at zero, repeated
        want = np.linalg.eigvals(a).astype(complex)
        got = eigenvalues(a)
        assert got.dtype == want.dtype and got.shape == want.shape
        assert got.tobytes() == want.tobytes()  # bit for bit: -0.0 is not 0.0


def test_non_finite_input_raises_as_numpys_does() -> None:
    a = np.eye(3)[None].copy()
    a[0, 1, 2] = np.inf
    for method in (eigenvalues, np.linalg.eigvals):
        with pytest.raises(np.linalg.LinAlgError, match="infs or NaNs"):
            method(a)

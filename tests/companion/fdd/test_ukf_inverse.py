"""The UKF's inverse (companion/fdd/ukf.py): numpy's own, bit for bit, and its error."""

import numpy as np
import pytest

from companion.fdd.ukf import inverse


def test_the_inverse_is_numpys_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    for _ in range(500):
        a = rng.standard_normal((6, 6)) * rng.uniform(1e-4, 1e2)
        s = a @ a.T + np.diag(rng.uniform(1e-8, 1.0, 6))
        np.testing.assert_array_equal(inverse(s), np.linalg.inv(s))


def test_a_singular_matrix_raises_as_numpys_does() -> None:
    with pytest.warns(RuntimeWarning), pytest.raises(np.linalg.LinAlgError, match="Singular"):
        inverse(np.zeros((6, 6)))
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.inv(np.zeros((6, 6)))

"""numpy.linalg's own gufuncs for the hot loops, without the wrappers' checks.

``np.linalg.inv`` and ``np.linalg.eigvals`` check their input's type and shape, set an
errstate that turns LAPACK's failure into an exception, and convert the result: for the
UKF's 6x6 and the planner's companion matrices that is as long as the LAPACK call. These
make the same LAPACK call (so the same result bit for bit) and raise the same errors
where the callers can meet them. tests/companion/test_linalg.py holds them to numpy's.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

_INV: Callable[..., np.ndarray] | None
_EIGVALS: Callable[..., np.ndarray] | None
try:
    from numpy.linalg import _umath_linalg

    _INV, _EIGVALS = _umath_linalg.inv, _umath_linalg.eigvals
except (ImportError, AttributeError):  # pragma: no cover - another numpy layout
    _INV = _EIGVALS = None


def inverse(S: np.ndarray) -> np.ndarray:
    """``np.linalg.inv`` of a float64 square matrix, at 2.4 us instead of 5.9. A singular
    ``S`` raises ``LinAlgError`` as ``np.linalg.inv`` does (after numpy's "invalid value"
    warning: the wrapper's errstate that turns it into the error costs as much again, for
    a case the UKF's S, at least R, never is)."""
    if _INV is None:  # pragma: no cover
        return np.linalg.inv(S)
    out: np.ndarray = _INV(S, signature="d->d")
    if not np.isfinite(out).all():
        raise np.linalg.LinAlgError("Singular matrix")
    return out


def eigenvalues(a: np.ndarray) -> np.ndarray:
    """``np.linalg.eigvals`` of a stack of float64 square matrices, always complex (numpy's
    returns the real parts alone when every imaginary part is 0: the same numbers). A
    non-finite input, or eigenvalues that do not converge, raise ``LinAlgError``."""
    if _EIGVALS is None:  # pragma: no cover
        return np.asarray(np.linalg.eigvals(a), dtype=complex)
    if not np.isfinite(a).all():
        raise np.linalg.LinAlgError("Array must not contain infs or NaNs")
    out: np.ndarray = _EIGVALS(a, signature="d->D")
    if not np.isfinite(out).all():
        raise np.linalg.LinAlgError("Eigenvalues did not converge")
    return out

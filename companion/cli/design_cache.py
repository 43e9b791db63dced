"""The LQR design, kept on disk between companion start-ups.

Designing takes a millisecond; importing python-control to do it takes 0.4 s of a
companion's start-up (docs/BENCHMARKS.md). The gain is a function of what the design is
given (``control.design_key``), of how it designs (``companion/control.py``'s source) and
of what solves it (the libraries' versions, the machine), so it is kept under a hash of
all of them: ``$QBALL_FTC_CACHE`` (default ``$XDG_CACHE_HOME/qball-ftc`` or
``~/.cache/qball-ftc``), one ``lqr-<key>.npy`` per design. A file read back is the same
float64 array as the design, bit for bit. A cache that cannot be found, read or written
is passed by: the design is made as without it.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import platform
import tempfile
from importlib import metadata
from pathlib import Path

import numpy as np

from companion import control
from companion.control import LqrGains, LqrWeights, design, design_key, gains_from
from companion.model import ModelParams

SOLVERS = ("control", "scipy", "numpy", "slycot")  # what the gain's last bits depend on


def cache_dir() -> Path | None:
    """Where designs are kept (None: nowhere; an empty or relative setting is unset)."""
    given = os.environ.get("QBALL_FTC_CACHE", "")
    if given:
        return Path(given)
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    if xdg and Path(xdg).is_absolute():
        return Path(xdg) / "qball-ftc"
    try:
        return Path.home() / ".cache" / "qball-ftc"
    except RuntimeError:  # no home to find (a user without a passwd entry)
        return None


def _how() -> bytes:
    """How a design is made here: the design code, the solvers' versions, the machine."""
    versions = []
    for name in SOLVERS:
        try:
            versions.append(f"{name}={metadata.version(name)}")
        except metadata.PackageNotFoundError:
            versions.append(f"{name}=-")
    where = f"{platform.machine()}|{platform.node()}|{','.join(versions)}"
    return Path(control.__file__).read_bytes() + where.encode()


def cached_design(p: ModelParams, weights: LqrWeights, folder: Path | None = None) -> LqrGains:
    """``control.design(p, weights)``, from the cache when it holds this design."""
    folder = folder or cache_dir()
    if folder is None:
        return design(p, weights)
    key = hashlib.sha256(design_key(p, weights).encode() + _how()).hexdigest()[:20]
    path = folder / f"lqr-{key}.npy"
    try:
        K = np.load(path, allow_pickle=False)
        if isinstance(K, np.ndarray) and K.dtype == np.float64 and np.isfinite(K).all():
            return gains_from(p, K)
    except Exception:  # no such design yet, or a file that is not one: design it anew
        pass
    gains = design(p, weights)
    _keep(path, np.hstack([gains.K_x, gains.K_i]))
    return gains


def _keep(path: Path, K: np.ndarray) -> None:
    """Write ``K`` whole or not at all (an unpredictable temporary, synced, renamed)."""
    with contextlib.suppress(OSError):  # a read-only or full disk only costs a design
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f"{path.name}.", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as fh:
                np.save(fh, K, allow_pickle=False)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        finally:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)

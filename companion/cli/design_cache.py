"""The LQR design, kept on disk between companion start-ups.

Designing takes a millisecond; importing python-control to do it takes a second, most
of a companion's start-up (docs/BENCHMARKS.md). The gain is a pure function of the
design model and the weights (``control.design_key``) and of the libraries that solve
it, so it is kept under that key: ``$QBALL_FTC_CACHE`` (default
``$XDG_CACHE_HOME/qball-ftc`` or ``~/.cache/qball-ftc``), one ``lqr-<key>.npy`` per
design. A file read back is the same float64 array as the design, bit for bit. A cache
that cannot be read or written is passed by: the design is made as without it.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
from importlib import metadata
from pathlib import Path

import numpy as np

from companion.control import LqrGains, LqrWeights, design, design_key, gains_from
from companion.model import ModelParams
from companion.state import N_STATES

SOLVERS = ("control", "scipy", "numpy", "slycot")  # what the gain's last bits depend on


def cache_dir() -> Path:
    if "QBALL_FTC_CACHE" in os.environ:
        return Path(os.environ["QBALL_FTC_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "qball-ftc"


def _versions() -> str:
    out = []
    for name in SOLVERS:
        try:
            out.append(f"{name}={metadata.version(name)}")
        except metadata.PackageNotFoundError:
            out.append(f"{name}=-")
    return ",".join(out)


def cached_design(p: ModelParams, weights: LqrWeights, folder: Path | None = None) -> LqrGains:
    """``control.design(p, weights)``, from the cache when it holds this design."""
    key = hashlib.sha256(f"{design_key(p, weights)}|{_versions()}".encode()).hexdigest()[:20]
    path = (folder or cache_dir()) / f"lqr-{key}.npy"
    try:
        K = np.load(path, allow_pickle=False)
        if K.shape == (4, N_STATES + 4) and K.dtype == np.float64 and np.isfinite(K).all():
            return gains_from(p, K)
    except (OSError, ValueError):
        pass  # no such design yet, or a file that is not one: design it
    gains = design(p, weights)
    K = np.hstack([gains.K_x, gains.K_i])
    with contextlib.suppress(OSError):  # a read-only home only costs the next start-up
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
        with tmp.open("wb") as fh:
            np.save(fh, K, allow_pickle=False)
        os.replace(tmp, path)
    return gains

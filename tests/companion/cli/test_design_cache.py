"""The LQR design kept on disk: read back bit for bit, keyed by what it depends on, and
never a reason to fail."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np

from companion.cli.design_cache import cached_design
from companion.control import LqrWeights, design
from companion.model import ModelParams

P, W = ModelParams(), LqrWeights()


def test_a_design_read_back_is_the_design_bit_for_bit(tmp_path: Path) -> None:
    direct = design(P, W)
    first = cached_design(P, W, tmp_path)  # designs and keeps it
    assert len(list(tmp_path.glob("lqr-*.npy"))) == 1
    again = cached_design(P, W, tmp_path)  # reads it back
    for got in (first, again):
        assert np.array_equal(got.K_x, direct.K_x) and np.array_equal(got.K_i, direct.K_i)
        assert np.array_equal(got.Cf, direct.Cf)


def test_another_model_or_weight_is_another_design(tmp_path: Path) -> None:
    cached_design(P, W, tmp_path)
    heavier = dataclasses.replace(P, mass_kg=1.6)
    got = cached_design(heavier, W, tmp_path)
    assert np.array_equal(got.K_x, design(heavier, W).K_x)
    cached_design(P, dataclasses.replace(W, r_wrench=(0.2, 10.0, 10.0, 200.0)), tmp_path)
    assert len(list(tmp_path.glob("lqr-*.npy"))) == 3


def _archive(path: Path, K: np.ndarray) -> None:
    with path.open("wb") as fh:
        np.savez(fh, K=K)


def test_a_damaged_or_unwritable_cache_only_costs_a_design(tmp_path: Path) -> None:
    want = design(P, W)
    cached_design(P, W, tmp_path)
    (path,) = tmp_path.glob("lqr-*.npy")
    for damage in (
        lambda: path.write_bytes(b""),  # a power cut before the data reached the disk
        lambda: path.write_bytes(b"not an array"),
        lambda: np.save(path, np.full((4, 16), np.nan)),  # the right shape, no design
        lambda: np.save(path, np.zeros((3, 3))),
        lambda: _archive(path, want.K_x),  # an archive, not an array
    ):
        damage()
        got = cached_design(P, W, tmp_path)
        assert np.array_equal(got.K_x, want.K_x) and np.array_equal(got.K_i, want.K_i)
        K = np.load(path, allow_pickle=False)  # and the file holds the design again
        assert np.array_equal(K, np.hstack([want.K_x, want.K_i]))
    assert list(tmp_path.glob("*.tmp")) == []  # no half-written files left behind
    blocked = tmp_path / "a-file"
    blocked.write_text("")  # the cache folder cannot be made under a file
    assert np.array_equal(cached_design(P, W, blocked / "cache").K_x, want.K_x)


def test_a_design_from_the_cache_needs_no_python_control(tmp_path: Path) -> None:
    code = (
        "import sys; from pathlib import Path\n"
        "from companion.cli.design_cache import cached_design\n"
        "from companion.control import LqrWeights\n"
        "from companion.model import ModelParams\n"
        f"cached_design(ModelParams(), LqrWeights(), Path({str(tmp_path)!r}))\n"
        "print('control' in sys.modules)\n"
    )
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
            for _ in range(2)]  # fmt: skip
    assert [r.stdout.strip() for r in runs] == ["True", "False"], [r.stderr for r in runs]

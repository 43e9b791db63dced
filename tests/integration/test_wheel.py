"""The built wheel carries what the commands need: installed into a fresh venv (not the
repository, not editable), ``qball-ftc run`` flies a shipped scenario by name."""

from __future__ import annotations

import json
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_the_wheel_flies_a_shipped_scenario_from_a_fresh_venv(tmp_path: Path) -> None:
    dist = tmp_path / "dist"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(dist), str(ROOT)],
        check=True,
        timeout=600,
    )
    (wheel,) = dist.glob("qball_ftc-*.whl")
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    python = env_dir / "bin" / "python"
    fresh_site = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    # The dependencies come from this venv (no download); the project itself only from
    # the wheel: a plain path entry, so this venv's editable finder is not loaded.
    (Path(fresh_site) / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run(
        [str(python), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)],
        check=True,
        timeout=300,
    )
    where = subprocess.run(
        [str(python), "-c", "import companion, sitl; print(companion.__file__, sitl.__file__)"],
        capture_output=True,
        text=True,
        check=True,
        cwd=tmp_path,
    ).stdout
    assert str(ROOT) not in where and where.count(fresh_site) == 2
    out = tmp_path / "out"
    r = subprocess.run(
        [
            *(str(env_dir / "bin" / "qball-ftc"), "run", "--scenario", "paper-fig8"),
            *("--mode", "nominal", "--out", str(out), "--quiet"),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["nominal"]["goal_reached"] is True
    assert (out / "nominal.mcap").stat().st_size > 0

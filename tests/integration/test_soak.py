"""Nothing lost under load (issue 11): a 10-minute real-time flight of the real processes
with the log on and a ground station attached. Slow: run it with ``pytest -m slow``."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from tests.integration.conftest import ROOT


@pytest.mark.slow
def test_ten_minutes_in_real_time_lose_no_frame_and_no_memory() -> None:
    r = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "soak.py"), "--duration-s", "600", "--realtime"],
        capture_output=True,
        text=True,
        timeout=1200,
        cwd=ROOT,
    )
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert "resends 0, bad frames 0, recorder dropped 0 (writer: 0)" in out, out
    for link in ("companion -> plant", "plant -> companion", "ground station (rx)"):
        sent, recorded = re.search(rf"{re.escape(link)}\s+(\d+)\s+(\d+)", out).groups()  # type: ignore[union-attr]
        assert int(sent) == int(recorded) > 0, (link, out)
    for proc in ("plant", "companion"):
        start, end = map(int, re.search(rf"^{proc}\s+(\d+)\s+(\d+)", out, re.M).groups())  # type: ignore[union-attr]
        assert end - start < 1024, (proc, out)  # under 1 MiB over ten minutes: flat

"""Where a short flight's wall time goes: one mode flown as ``qball-ftc run`` flies it
(``fly_mode``: the plant and the companion started side by side on two CPUs,
``lone_cpus``, lockstep, recording on), then its PNG, with the time of each line the
companion prints.

    OPENBLAS_NUM_THREADS=1 python bench/startup_timeline.py [--duration-s 2] [--no-pin]
"""

from __future__ import annotations

import argparse
import re
import tempfile
import time
from pathlib import Path

from companion import scenario as scenario_mod
from companion.flights.process import fly_mode, lone_cpus
from companion.log.report import import_pyplot, report


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration-s", type=float, default=2.0)
    p.add_argument("--no-pin", action="store_true", help="as run --no-pin: unpinned")
    args = p.parse_args()
    t0 = time.perf_counter()

    def stamp(what: str) -> None:
        print(f"{time.perf_counter() - t0:7.3f} s  {what}", flush=True)

    import_pyplot()  # run imports it beside the flight
    stamp("pyplot imported (run: on a thread beside the flight)")
    with tempfile.TemporaryDirectory() as tmp:
        text = scenario_mod.find("paper-lab").read_text()
        scenario = Path(tmp) / "short.toml"
        scenario.write_text(
            re.sub(r"duration_s = [0-9.]+", f"duration_s = {args.duration_s}", text)
        )
        t0 = time.perf_counter()
        stamp("flight starts")
        record = fly_mode(
            scenario,
            Path(tmp),
            "ftc+replan",
            cpus=None if args.no_pin else lone_cpus(),
            on_line=lambda line: stamp(line[:80]),
            figure_series=Path(tmp) / "series",
        )
        stamp(f"both processes gone (ok {record['ok']})")
        report(Path(tmp) / "ftc+replan.mcap", Path(tmp), Path(tmp) / "series")  # as run does
        stamp("PNG and summary written")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

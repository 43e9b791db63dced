"""Long fuzz run of both processes' frame decoders: tests/test_fuzz_frames.py's harness, for longer.

Each case is 1-4 datagrams of one kind (random bytes, mutated valid frames, valid frames
with hostile values), fed to a fresh plant endpoint, a fresh companion session (its
receive path) and a fresh ground-station port, each checked against the test's oracle.
A case is reproducible from its seed alone (printed for every crash or mismatch).

Run:  python bench/fuzz_frames.py --cases 100000 [--seed N]
"""

from __future__ import annotations

import argparse
import random
import sys
import time
import traceback
from collections import Counter
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from tests.test_fuzz_frames import (  # noqa: E402  (the harness is the test's)
    CASE_KINDS,
    OUTCOMES,
    PLANT_COUNTERS,
    PLANT_NOT_IN_TOTAL,
    CompanionHarness,
    GcsHarness,
    PlantHarness,
    make_case,
)

MAX_REPORTED = 5

# Row order per target: (label, what it means). Anything else the harness tallied (which
# kinds of frame an outcome was) is printed after these. Every frame and truncated tail is
# counted, acted on, or benign (OUTCOMES); none is dropped without a trace.
ROWS: dict[str, list[tuple[str, str]]] = {
    "plant": [
        ("frames", "decoded frames, BAD_DATA too"),
        ("truncated tails", "datagrams ending in a partial frame"),
        *(
            (k, f"counted: counters.{k}" + (" (not in total())" if k in PLANT_NOT_IN_TOTAL else ""))
            for k in PLANT_COUNTERS
        ),
        ("stepped", "acted: stepped the physics"),
        ("answered", "acted: answered (heartbeat, param read)"),
        ("applied", "acted: parameter set or failure injected"),
        ("unsupported_ack", "acted: answered COMMAND_ACK UNSUPPORTED"),
        ("pwm_clamped channels", "counters.pwm_clamped, in channels"),
    ],
    "companion": [
        ("frames", "decoded frames, BAD_DATA too"),
        ("truncated tails", "datagrams ending in a partial frame"),
        ("bad_signature", "counted: counters.bad_signature"),
        ("bad_frames", "counted: counters.bad_frames"),
        ("foreign", "counted: counters.foreign (not (1, 1))"),
        ("rejected", "counted: assembler.rejected (non-finite)"),
        ("state half", "acted: ATTITUDE/LOCAL_POSITION_NED kept"),
        ("truth", "acted: finite W_TRUEn, metrics + record"),
        ("forwarded", "acted: HEARTBEAT/STATUSTEXT to the GCS"),
        ("recorded only", "benign: in the raw log, otherwise unused"),
    ],
    "ground station": [
        ("frames", "decoded frames, BAD_DATA too"),
        ("truncated tails", "datagrams ending in a partial frame"),
        ("bad_signature", "counted: bad_signature"),
        ("bad_frames", "counted: bad_frames"),
        ("not_for_us", "counted: not_for_us (goal for another)"),
        ("goal accepted", "acted: a finite goal tuple"),
        ("goal refused", "acted: a refusal reason"),
        ("not a command", "benign: not a command (heartbeat etc.)"),
    ],
}
TARGETS = {
    "plant": "sitl.endpoint.PlantEndpoint.on_datagram (lockstep)",
    "companion": "companion.session.Session.run(0.0): its receive path",
    "ground station": "companion.link.ground_station.GroundStation.poll",
}


def _plant(datagrams: list[bytes]) -> Counter[str]:
    h = PlantHarness()
    for k, data in enumerate(datagrams):
        h.feed(data, now_s=0.01 * k)
    return h.tally


def _companion(datagrams: list[bytes]) -> Counter[str]:
    h = CompanionHarness()
    h.feed(datagrams)
    return h.tally


def _gcs(datagrams: list[bytes]) -> Counter[str]:
    h = GcsHarness()
    h.feed(datagrams)
    return h.tally


RUNNERS: dict[str, Callable[[list[bytes]], Counter[str]]] = {
    "plant": _plant,
    "companion": _companion,
    "ground station": _gcs,
}


def run(cases: int, seed: int) -> int:
    master = random.Random(seed)
    tallies = {(t, k): Counter[str]() for t in RUNNERS for k in CASE_KINDS}
    per_kind: dict[str, Counter[str]] = {k: Counter() for k in CASE_KINDS}
    failures: dict[str, list[str]] = {"crash": [], "mismatch": []}
    n_fail = Counter[tuple[str, str]]()
    t0 = time.perf_counter()
    for i in range(cases):
        kind = CASE_KINDS[i % len(CASE_KINDS)]
        case_seed = master.getrandbits(64)
        datagrams = make_case(random.Random(case_seed), kind)
        per_kind[kind]["cases"] += 1
        per_kind[kind]["datagrams"] += len(datagrams)
        per_kind[kind]["bytes"] += sum(map(len, datagrams))
        for target, runner in RUNNERS.items():
            try:
                tallies[target, kind].update(runner(datagrams))
                continue
            except AssertionError:
                what, where = "mismatch", traceback.format_exc()
            except Exception:
                what, where = "crash", traceback.format_exc()
            n_fail[what, target] += 1
            if len(failures[what]) < MAX_REPORTED:
                failures[what].append(
                    f"{what} in {target}: case {i}, make_case(random.Random({case_seed}), "
                    f"{kind!r})\n  datagrams={[d.hex() for d in datagrams]}\n"
                    + "".join(where.splitlines(keepends=True)[-4:])
                )
    wall_s = time.perf_counter() - t0
    _print(cases, seed, per_kind, tallies, n_fail, failures, wall_s)
    return 1 if n_fail else 0


def _print(
    cases: int,
    seed: int,
    per_kind: dict[str, Counter[str]],
    tallies: dict[tuple[str, str], Counter[str]],
    n_fail: Counter[tuple[str, str]],
    failures: dict[str, list[str]],
    wall_s: float,
) -> None:
    width = 66
    head = f"{'':<{width}}" + "".join(f"{k:>11}" for k in (*CASE_KINDS, "total"))

    def line(label: str, values: list[int]) -> str:
        return f"{label:<{width}}" + "".join(f"{v:>11}" for v in (*values, sum(values)))

    print(f"fuzz_frames: {cases} cases, seed {seed}")
    print(head)
    for row in ("cases", "datagrams", "bytes"):
        print(line(row, [per_kind[k][row] for k in CASE_KINDS]))
    for target, rows in ROWS.items():
        print(f"\n{target}: {TARGETS[target]}")
        print(head)
        labels = [r for r, _ in rows]
        for label, meaning in rows:
            print(
                line(
                    f"  {label}: {meaning}"[:width], [tallies[target, k][label] for k in CASE_KINDS]
                )
            )
        extra = sorted({x for k in CASE_KINDS for x in tallies[target, k]} - {*labels, "goal"})
        for label in extra:
            print(line(f"    {label}"[:width], [tallies[target, k][label] for k in CASE_KINDS]))
        t = Counter[str]()
        for k in CASE_KINDS:
            t.update(tallies[target, k])
        classes = {c: sum(t[k] for k in keys) for c, keys in OUTCOMES[target].items()}
        print(
            f"  accounting: frames + tails = {t['frames'] + t['truncated tails']} = "
            + " + ".join(f"{c} {n}" for c, n in classes.items())
        )
    print()
    for (what, target), n in sorted(n_fail.items()):
        print(f"{what}es in {target}: {n}")
    print(f"crashes: {sum(n for (w, _), n in n_fail.items() if w == 'crash')} (must be 0)")
    print(f"oracle mismatches: {sum(n for (w, _), n in n_fail.items() if w == 'mismatch')}")
    for text in failures["crash"] + failures["mismatch"]:
        print(text)
    print(f"wall time: {wall_s:.1f} s ({1e3 * wall_s / max(cases, 1):.2f} ms per case)")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", type=int, default=10_000, help="cases to run (default 10000)")
    p.add_argument("--seed", type=int, default=1, help="seed of the case sequence (default 1)")
    args = p.parse_args(argv)
    return run(args.cases, args.seed)


if __name__ == "__main__":
    sys.exit(main())

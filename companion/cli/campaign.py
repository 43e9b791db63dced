"""``qball-ftc campaign``: a Monte Carlo sweep of real flights (SPEC 7.1).

Every combination of the campaign's axes is one lockstep flight of plant and companion
over loopback UDP, on a local pool (default) or a Dask cluster (``--scheduler``). Rows go
to ``DIR/results.csv`` as runs finish; runs already there with status ``ok`` are skipped
(resume), failed ones are flown again. Rows of runs the campaign no longer has move to
``DIR/results.old.csv`` (and come back if the campaign has them again). Then
``DIR/campaign.png`` and ``DIR/summary.md``, of the campaign's runs only.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from companion.errors import ConfigError
from companion.flights import campaign as campaign_mod
from companion.flights import campaign_report, execute, results
from companion.flights.process import loop_cpus


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "campaign",
        help="a Monte Carlo sweep of real flights (local pool or a Dask cluster)",
        description="Fly every combination of a campaign file's axes as a lockstep flight "
        "over loopback UDP; DIR/results.csv (one row per run, resumable), DIR/campaign.png "
        "and DIR/summary.md.",
    )
    p.add_argument("campaign", metavar="CAMPAIGN.toml")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument(
        "--workers",
        type=_positive,
        default=None,
        metavar="N",
        help="flights at a time on this machine (default: one per CPU)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="fly on the Dask cluster whose scheduler is at ADDRESS (tcp://host:8786)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=_campaign)


def _positive(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {n}")
    return n


def _campaign(args: argparse.Namespace) -> int:
    if args.scheduler and args.workers:
        raise ConfigError("--workers is for the local pool; a cluster has its own workers")
    campaign = campaign_mod.load(args.campaign)  # a run the companion would refuse stops here
    runs = list(campaign.runs)
    client = execute.connect(args.scheduler) if args.scheduler else None
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot create ({exc.strerror})") from None
    axes = tuple(a.path for a in campaign.axes)
    rows = _resume(out, runs)
    todo = [r for r in runs if rows.get(r.run_id, {}).get("status") != "ok"]
    workers = args.workers or max(len(loop_cpus()), 1)
    where = f"on {args.scheduler}" if client else f"with {workers} workers"
    print(
        f"campaign {campaign.name}: {len(runs)} runs, {len(runs) - len(todo)} done already, "
        f"{len(todo)} to fly {where}",
        flush=True,
    )
    if client is None and workers > max(len(loop_cpus()), 1):
        print(f"note: {workers} workers on {max(len(loop_cpus()), 1)} CPUs share them, unpinned")
    by_id = {r.run_id: r for r in runs}
    from tqdm import tqdm

    bar = tqdm(total=len(todo), unit="run", desc="campaign", disable=args.quiet or None)
    failed = 0

    def on_done(outcome: execute.Outcome) -> None:
        nonlocal failed
        rows[outcome.run_id] = results.row(by_id[outcome.run_id], outcome)
        results.write(out, [rows[r.run_id] for r in runs if r.run_id in rows], axes)
        if outcome.mcap is not None:
            (out / "logs").mkdir(exist_ok=True)
            (out / "logs" / f"{outcome.run_id}.mcap").write_bytes(outcome.mcap)
        failed += not outcome.ok
        if not outcome.ok:
            bar.write(f"run {outcome.run_id} failed: {outcome.error}")
        bar.set_postfix_str(f"{failed} failed")
        bar.update()

    tasks = [execute.Task(r.run_id, r.scenario_toml, r.mode, campaign.keep_logs) for r in todo]
    try:
        if client is not None:
            with client:
                execute.run_dask(client, tasks, on_done)
        else:
            execute.run_local(tasks, workers, on_done)
    except KeyboardInterrupt:
        bar.close()
        done = sum(rows.get(r.run_id, {}).get("status") == "ok" for r in runs)
        print(f"{done} of {len(runs)} runs done in {out / results.RESULTS}: the same command "
              "flies the rest")  # fmt: skip
        raise
    bar.close()
    final = [rows[r.run_id] for r in runs if r.run_id in rows]
    results.write(out, final, axes)
    _report(campaign, final, axes, out)
    return 1 if any(r["status"] != "ok" for r in final) else 0


def _resume(out: Path, runs: list[campaign_mod.Run]) -> dict[str, results.Row]:
    """The rows of this campaign's runs already flown (in either file); rows of runs it no
    longer has go to ``results.old.csv``, never lost."""
    ids = {r.run_id for r in runs}
    done = {**results.read(out, results.OLD), **results.read(out)}
    old = {k: r for k, r in done.items() if k not in ids}
    if old:
        results.write(out, list(old.values()), (), results.OLD)
    elif (out / results.OLD).exists():
        (out / results.OLD).unlink()  # every row in it is back in results.csv
    moved = len(set(results.read(out)) - ids)
    if moved:
        print(f"{moved} rows of runs this campaign no longer has: moved to {results.OLD}")
    return {k: r for k, r in done.items() if k in ids}


def _report(
    campaign: campaign_mod.Campaign, rows: list[results.Row], axes: tuple[str, ...], out: Path
) -> None:
    from companion.flights import campaign_plot  # matplotlib: only when there is a report

    limit, plan_limit = campaign_mod.limits(campaign)
    text = campaign_report.markdown(campaign.name, rows, limit, plan_limit, campaign.base_path)
    (out / "summary.md").write_text(text, encoding="utf-8")
    campaign_plot.plot(rows, axes, out / "campaign.png", limit)
    print(text)
    for name in (results.RESULTS, "campaign.png", "summary.md"):
        print(f"{name}: {out / name}")
    n_failed = sum(r["status"] != "ok" for r in rows)
    if n_failed:
        print(f"{n_failed} runs failed: their errors are in {out / results.RESULTS}")

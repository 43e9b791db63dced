"""Logs that cannot be read as logs: one line naming the problem, nothing written."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from mcap.writer import Writer

from companion.errors import ConfigError
from companion.log.reader import export_tlog, recover
from companion.log.report import report


def a_log(path: Path) -> Path:
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        ch = w.register_channel("/mavlink/gcs", "mavlink", 0)
        for k in range(2000):
            w.add_message(ch, k * 1_000_000, b"\xfd" + bytes(40), k * 1_000_000)
        w.finish()
    return path


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda p: p.write_bytes(b"hello, not a log\n" * 10), "not an MCAP log (no MCAP magic"),
        (
            lambda p: p.write_bytes(a_log(p).read_bytes()[:20_000]),
            "truncated MCAP log (no end: was its writer killed?); qball-ftc recover",
        ),
    ],
    ids=["foreign", "truncated"],
)
def test_report_and_export_refuse_it_and_write_nothing(
    tmp_path: Path, make: Callable[[Path], object], words: str
) -> None:
    log = tmp_path / "in.mcap"
    make(log)
    with pytest.raises(ConfigError) as err:
        report(log, tmp_path / "report")
    assert words in str(err.value) and not (tmp_path / "report").exists()
    with pytest.raises(ConfigError) as err:
        export_tlog(log, tmp_path / "out.tlog")
    assert words in str(err.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.mcap"]  # no half file


def test_recover_refuses_a_foreign_file_and_keeps_what_a_truncated_one_holds(
    tmp_path: Path,
) -> None:
    foreign = tmp_path / "foreign.mcap"
    foreign.write_bytes(b"\x00" * 100)
    with pytest.raises(ConfigError, match="not an MCAP log"):
        recover(foreign, tmp_path / "fixed.mcap")
    assert not (tmp_path / "fixed.mcap").exists()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(a_log(tmp_path / "whole.mcap").read_bytes()[:20_000])
    info = recover(cut, tmp_path / "fixed.mcap")
    assert not info.complete and info.messages > 0

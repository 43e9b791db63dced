"""The recorder keeps a period's records in the order they were decided, also when the
period's numbers are recorded after its command was sent (session.py)."""

from __future__ import annotations

import json
from pathlib import Path

from companion.log.reader import messages_as_written
from companion.log.writer import Recorder

TOPICS = ("/mavlink/plant_to_companion", "/mavlink/companion_to_plant", "/companion/decision")


def test_records_made_after_the_command_go_before_it(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "run.mcap", "", {})
    for period in range(3):
        t_ns = period * 5_000_000
        rec.raw("plant_rx", b"state %d" % period, t_ns, t_ns)
        mark = rec.mark()
        rec.raw("plant_tx", b"command %d" % period, t_ns, t_ns)
        with rec.insert_at(mark):
            rec.json("decision", {"t_s": period, "text": f"decided {period}"}, t_ns, t_ns)
        rec.end_step()
    rec.close()
    order = [(m.topic, m.data) for m in messages_as_written(tmp_path / "run.mcap", TOPICS)]
    texts = [d if t.startswith("/mavlink") else json.loads(d)["text"].encode() for t, d in order]
    assert texts == [
        item
        for period in range(3)
        for item in (b"state %d" % period, b"decided %d" % period, b"command %d" % period)
    ]

"""The Foxglove layout shipped in docs/ reads topics and fields the log really has."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from companion.log.channels import CHANNELS

LAYOUT = Path(__file__).resolve().parents[3] / "docs" / "foxglove-layout.json"
# "/topic{filter}.field[index]": Foxglove's message path syntax, as far as the layout uses it
MESSAGE_PATH = re.compile(r"^(?P<topic>/[a-z_/]+)(\{(?P<filter>[a-z_]+)==\d+\})?\.(?P<field>\w+)")


def _paths(config: dict[str, Any]) -> list[str]:
    return [p["value"] for p in config.get("paths", [])]


def _schema(topic: str) -> dict[str, Any]:
    found = [schema for t, _, schema, _ in CHANNELS.values() if t == topic]
    assert found, f"{topic}: no such topic in the log"
    assert found[0] is not None, f"{topic}: raw frames, Foxglove cannot plot them"
    return found[0]


def test_every_plotted_path_is_a_field_of_a_logged_topic() -> None:
    layout = json.loads(LAYOUT.read_text())
    paths = [p for c in layout["configById"].values() for p in _paths(c)]
    topics = set()
    for value in paths:
        match = MESSAGE_PATH.match(value)
        assert match, value
        props = _schema(match["topic"])["properties"]
        assert match["field"] in props, value
        if match["filter"]:
            assert match["filter"] in props, value
        topics.add(match["topic"])
    assert topics == {  # position vs reference, PWM, w_hat vs the true w, the decisions
        "/vehicle/state", "/companion/reference", "/companion/control", "/companion/fdd",
        "/truth/fault", "/companion/decision",
    }  # fmt: skip


def test_the_panels_named_in_the_tree_are_configured_and_the_topics_exist() -> None:
    layout = json.loads(LAYOUT.read_text())
    names = re.findall(r'"([A-Za-z0-9]+![a-z]+)"', json.dumps(layout["layout"]))
    assert sorted(names) == sorted(layout["configById"])
    for config in layout["configById"].values():
        for topic in [config.get("topicPath"), *config.get("topics", {})]:
            if topic:
                _schema(topic)

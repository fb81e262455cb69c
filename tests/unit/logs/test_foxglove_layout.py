"""configs/foxglove/homing.json: a Foxglove layout whose every plotted path is a field the logs
write (a renamed channel or field would leave an empty plot nobody notices)."""

from __future__ import annotations

import json

from companion.logs.mcap_sink import TOPICS
from companion.logs.schemas import SCHEMAS
from companion.logs.truth import TOPICS as TRUTH_TOPICS
from tests.conftest import CONFIGS


def _field_exists(schema: dict, path: list[str]) -> bool:
    node = schema
    for key in path:
        if "oneOf" in node:
            node = next(x for x in node["oneOf"] if x.get("type") == "object")
        props = node.get("properties", {})
        if key not in props:
            return False
        node = props[key]
    return True


def test_every_path_of_the_layout_is_a_logged_field() -> None:
    layout = json.loads((CONFIGS / "foxglove" / "homing.json").read_text())
    panels = layout["configById"]
    assert {k.split("!")[0] for k in panels} >= {"3D", "Plot", "RosOut", "StateTransitions"}
    topics = {**TOPICS, **TRUTH_TOPICS}
    paths = [p["value"] for c in panels.values() for p in c.get("paths", [])]
    assert len(paths) >= 10
    for value in paths:
        topic, *fields = value.split(".")
        assert topic in topics, value
        assert _field_exists(SCHEMAS[topics[topic]], fields), value
    three_d = next(c for k, c in panels.items() if k.startswith("3D!"))
    assert set(three_d["topics"]) <= set(topics)
    assert all(topics[t] == "foxglove.SceneUpdate" for t in three_d["topics"])
    log_panel = next(c for k, c in panels.items() if k.startswith("RosOut!"))
    assert topics[log_panel["topicToRender"]] == "foxglove.Log"
    # Every panel id in the tree is configured, and every configured panel is in the tree.
    def leaves(node: object) -> list[str]:
        if isinstance(node, str):
            return [node]
        assert isinstance(node, dict)
        return leaves(node["first"]) + leaves(node["second"])
    assert sorted(leaves(layout["layout"])) == sorted(panels)

"""config/foxglove_layout.json: the shipped Foxglove layout parses, configures every panel, and
shows only the project's topics, each plotted index under its signal's name."""

from __future__ import annotations

import json
import re
from pathlib import Path

from input_design_ros.nodes import messages as M

ROOT = Path(__file__).resolve().parents[2]
LAYOUT = ROOT / "config" / "foxglove_layout.json"
PROJECT_TOPICS = {"/" + t for t in (M.STATE, M.APPLIED, M.COMMANDS, M.ODOM, M.PLANT_INFO, M.MODEL, M.UNCERTAINTY,
                                    M.PLAN, M.PREDICTED, M.EPOCH)} | {M.DIAGNOSTICS, M.CLOCK, "/rosout"}


def _topic_of(path: str) -> str:
    return re.match(r"(/[^.{\[]*)", path).group(1)


def _layout_panels(node) -> list[str]:
    return [node] if isinstance(node, str) else _layout_panels(node["first"]) + _layout_panels(node["second"])


def test_foxglove_layout_parses_and_uses_the_project_topics():
    from input_design_ros.nodes.identifier import Identifier
    from input_design_ros.plants.aircraft import DEFAULT_CONTROLS, DEFAULT_STATES

    layout = json.loads(LAYOUT.read_text())
    assert {"configById", "layout", "globalVariables", "userNodes", "playbackConfig"} <= set(layout)
    configs = layout["configById"]
    # Every panel in the tree is configured, appears once, and says what it shows.
    panels = []
    for panel in _layout_panels(layout["layout"]):
        panels.append(panel)
        if panel.startswith("Tab!"):
            for tab in configs[panel]["tabs"]:
                assert tab["title"]
                panels += _layout_panels(tab["layout"])
    assert sorted(panels) == sorted(configs) and len(panels) == len(set(panels))
    assert {p.split("!")[0] for p in panels} >= {"Plot", "RawMessages", "DiagnosticSummary", "3D", "Tab"}
    assert all(configs[p].get("foxglovePanelTitle") for p in panels)

    scripts = list(layout["userNodes"].values())
    produced = set()
    for script in scripts:
        code = script["sourceCode"]
        inputs = re.findall(r'"(/[^"]+)"', re.search(r"export const inputs = \[([^\]]*)\]", code).group(1))
        assert set(inputs) <= PROJECT_TOPICS
        produced.add(re.search(r'export const output = "([^"]+)"', code).group(1))
    assert all(t.startswith("/studio_script/") for t in produced)

    used = set()
    figures = list(Identifier._figures(type("E", (), {"trace_gamma": 0, "trace_cov": 0, "rmse": 0, "sigma2": 0,
                                                      "samples": 0, "rank": 0})()))
    names = {"/" + M.UNCERTAINTY: figures, "/" + M.STATE: list(DEFAULT_STATES),
             "/" + M.APPLIED: list(DEFAULT_CONTROLS), "/" + M.COMMANDS: list(DEFAULT_CONTROLS),
             "/" + M.EPOCH: ["epoch", "solve_time_s", "iterations", "predicted_trace_gamma"]}
    for panel in panels:
        config = configs[panel]
        for p in config.get("paths", []):
            topic = _topic_of(p["value"])
            used.add(topic)
            index = int(re.search(r"\.position\[(\d+)\]$", p["value"]).group(1))
            assert names[topic][index] in p["label"], (p["value"], p["label"])  # the index is that name's
            assert f"position[{index}]" in p["label"] or f"position[{index}]" in p["value"]
        for key in ("topicPath", "topicToRender"):
            if key in config:
                used.add(_topic_of(config[key]))
        used |= set(config.get("topics", {}))
    assert used <= PROJECT_TOPICS | produced, used - PROJECT_TOPICS - produced
    assert {"/aircraft/state", "/aircraft/applied_controls", "/aircraft/controls", "/input_design/uncertainty",
            "/input_design/plan", "/diagnostics", "/aircraft/odom"} <= used
    assert configs["3D!aircraft"]["followTf"] == "base_link"

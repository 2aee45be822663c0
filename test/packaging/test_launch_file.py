"""launch/demo.launch.py starts exactly the graph `input-design demo` starts.

`launch` and `launch_ros` are not installable here, so the test runs the file against minimal
stand-ins that record what it builds; a real Jazzy install then runs the same description.
"""

from __future__ import annotations

import importlib.util
import sys
import types
from pathlib import Path

import pytest

from input_design_ros.nodes.demo_graph import config_path, demo_graph

ROOT = Path(__file__).resolve().parents[2]
LAUNCH_FILE = ROOT / "launch" / "demo.launch.py"


class _Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _Config:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context[self.name]


@pytest.fixture
def launch_module(monkeypatch):
    fakes = {
        "launch": {"LaunchDescription": _Recorded},
        "launch.actions": {n: type(n, (_Recorded,), {}) for n in
                           ("DeclareLaunchArgument", "EmitEvent", "OpaqueFunction", "RegisterEventHandler")},
        "launch.event_handlers": {"OnProcessExit": type("OnProcessExit", (_Recorded,), {})},
        "launch.events": {"Shutdown": type("Shutdown", (_Recorded,), {})},
        "launch.substitutions": {"LaunchConfiguration": _Config},
        "launch_ros": {}, "launch_ros.actions": {"Node": type("Node", (_Recorded,), {})},
    }
    for name, attrs in fakes.items():
        module = types.ModuleType(name)
        module.__dict__.update(attrs)
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location("demo_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_launch_file_starts_the_demo_graph(launch_module, tmp_path):
    description = launch_module.generate_launch_description()
    actions = description.args[0]
    declared = {a.args[0]: a.kwargs["default_value"] for a in actions if type(a).__name__ == "DeclareLaunchArgument"}
    assert declared["aircraft"] == "c172" and declared["fast"] == "false"
    graph_function = [a for a in actions if type(a).__name__ == "OpaqueFunction"][0].kwargs["function"]
    context = {"aircraft": "f16", "fast": "true", "duration": "42", "method": "sdp", "seed": "3",
               "out": str(tmp_path), "params_file": ""}
    built = graph_function(context)
    nodes = [a for a in built if type(a).__name__ == "Node"]
    expected = demo_graph(tmp_path, True, 42.0, 3, "sdp")
    assert [n.kwargs["executable"] for n in nodes] == [s.executable for s in expected]
    for node, spec in zip(nodes, expected):
        assert node.kwargs["package"] == "input_design_ros"
        assert node.kwargs["parameters"] == [str(config_path("f16")), spec.overrides]
    end = [a for a in built if type(a).__name__ == "RegisterEventHandler"][0]
    assert end.args[0].kwargs["target_action"] is nodes[-1]  # the flight ends with the bridge


def test_a_params_file_replaces_the_shipped_one(launch_module, tmp_path):
    """issue 20: any scenario runs without editing a shipped file (demo --params, launch params_file:=)."""
    actions = launch_module.generate_launch_description().args[0]
    graph_function = [a for a in actions if type(a).__name__ == "OpaqueFunction"][0].kwargs["function"]
    mine = tmp_path / "mine.yaml"
    context = {"aircraft": "unstable", "fast": "true", "duration": "0", "method": "", "seed": "0",
               "out": str(tmp_path), "params_file": str(mine)}
    nodes = [a for a in graph_function(context) if type(a).__name__ == "Node"]
    assert nodes and all(n.kwargs["parameters"][0] == str(mine) for n in nodes)

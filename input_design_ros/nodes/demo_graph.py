"""The demo's ROS graph, described once: which nodes, in which order, with which parameters.

``input-design demo`` starts it as processes (ros2 launch is not installable here) and
``launch/demo.launch.py`` starts the same nodes with the same parameters in a real Jazzy
install.  No ROS import here.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

from input_design_ros.parameters import shipped_config


@dataclass(frozen=True)
class DemoPlant:
    """A plant the demo can fly: its params file (in config/) and default simulated seconds."""

    config: str
    duration_s: float


# The demo's plant choices (``--plant``, launch ``plant:=``): one row each.  A field plant's
# file sets ``model: dmdc`` (the cylinder wake, linear_field).
DEMO_PLANTS = {
    "c172": DemoPlant("c172.yaml", 120.0),
    "f16": DemoPlant("f16.yaml", 300.0),
    "linear": DemoPlant("example.yaml", 30.0),
    "linear_field": DemoPlant("linear_field.yaml", 30.0),
    "cylinder": DemoPlant("cylinder_demo.yaml", 90.0),
}
AIRCRAFT_CONFIGS = {name: plant.config for name, plant in DEMO_PLANTS.items()}  # the older name


@dataclass(frozen=True)
class NodeSpec:
    """One node: its executable (``ros2 run input_design_ros <executable>``), module, and the
    parameters given on top of the params file."""

    executable: str
    module: str
    overrides: dict = field(default_factory=dict)

    def command(self, params_file: Path) -> list[str]:
        """The process to start: this interpreter, the node's module, its ROS arguments."""
        args = [sys.executable, "-m", self.module, "--ros-args", "--params-file", str(params_file)]
        for key, value in self.overrides.items():
            args += ["-p", f"{key}:={_ros_value(value)}"]
        return args


def _ros_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def config_path(aircraft: str) -> Path:
    """The params file the demo flies ``aircraft`` (any :data:`DEMO_PLANTS` name) with."""
    if aircraft not in AIRCRAFT_CONFIGS:
        raise ValueError(f"--plant must be one of {', '.join(AIRCRAFT_CONFIGS)}, got {aircraft!r}")
    return shipped_config(AIRCRAFT_CONFIGS[aircraft])


def demo_graph(out: Path, fast: bool, duration_s: float, seed: int, method: str | None = None) -> list[NodeSpec]:
    """The nodes in start order: recorder, identifier, planner, then the bridge (which waits
    for the other three to subscribe, so nobody misses the first sample)."""
    sim = {"use_sim_time": True} if fast else {}
    planner = dict(sim, seed=seed)
    if method is not None:
        planner["method"] = method
    return [
        NodeSpec("recorder", "input_design_ros.nodes.recorder", dict(sim, bag_path=str(out / "bag"))),
        NodeSpec("identifier", "input_design_ros.nodes.identifier", dict(sim, save_dir=str(out))),
        NodeSpec("planner", "input_design_ros.nodes.planner", planner),
        NodeSpec("sim_bridge", "input_design_ros.nodes.sim_bridge",
                 {"mode": "lockstep" if fast else "real_time", "duration_s": float(duration_s), "seed": seed,
                  "wait_for_subscribers": 3}),
    ]

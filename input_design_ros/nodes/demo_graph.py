"""The demo's ROS graph, described once: which nodes, in which order, with which parameters.

``input-design demo`` starts it as processes (ros2 launch is not installable here) and
``launch/demo.launch.py`` starts the same nodes with the same parameters in a real Jazzy
install.  :func:`flight_params` merges the demo's params file (a plant's shipped one or
``--params FILE``) with ``-p name:=value`` overrides into the one file every node is given
(``<out>/params.yaml``: it records what was flown).  No ROS import here.
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from input_design_ros.parameters import BY_NAME, shipped_config, unknown_keys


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
    "unstable": DemoPlant("unstable.yaml", 60.0),  # open-loop unstable linear plant: the envelope's test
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


# Parameters the demo sets on every node from its own options (``--out``, ``--fast``, the start
# protocol): a ``-p`` for one of them is refused, naming the option.  ``seed``, ``method`` and
# ``duration_s`` have options too (``--seed``, ``--method``, ``--duration``); a ``-p`` for them
# works like the option (``input_design_ros.cli.demo``).
DEMO_OWNED = {"use_sim_time": "--fast", "mode": "--fast", "bag_path": "--out", "save_dir": "--out",
              "wait_for_subscribers": None}
# The options that a -p may give instead: parameter -> option.
DEMO_OPTIONS = {"seed": "--seed", "method": "--method", "duration_s": "--duration"}


class ParamsError(ValueError):
    """A ``--params`` file or ``-p`` mistake: one line naming the key (the CLI exits 2)."""


class _RosYamlLoader(yaml.SafeLoader):
    """YAML as rcl types a value: ``1e-3`` is a number (PyYAML's YAML 1.1 needs ``1.0e-3``), a
    date is a string."""


_RosYamlLoader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != "tag:yaml.org,2002:timestamp"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_RosYamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"), list("-+0123456789."))


class _ParamsDumper(yaml.SafeDumper):
    """Block mappings, lists on one line (``u_min: [-1.0, -1.0]``), as the shipped files."""


_ParamsDumper.add_representer(
    list, lambda dumper, data: dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=True))


def ros_value(text: str) -> Any:
    """The value of ``-p name:=TEXT`` as ROS parses it: a YAML scalar or list (``40``, ``6.5``,
    ``true``, ``sdp``, ``[0.1, 0.2]``); empty text is the empty string."""
    if text.strip() == "":
        return ""
    try:
        return yaml.load(text, Loader=_RosYamlLoader)
    except yaml.YAMLError as exc:
        first = str(exc).strip().splitlines()[0]
        raise ParamsError(f"not a YAML value: {text!r} ({first})") from None


def parse_overrides(items) -> dict[str, Any]:
    """``-p name:=value`` items -> {name: value}, in order (a later one wins), every name checked
    against the parameter table (the nearest name in the message) and every value against its row."""
    out: dict[str, Any] = {}
    for item in items or ():
        name, sep, text = str(item).partition(":=")
        name = name.strip()
        if not sep or not name:
            raise ParamsError(f"-p {item!r}: expected name:=value (e.g. -p horizon_steps:=40)")
        try:
            value = ros_value(text)
        except ParamsError as exc:
            raise ParamsError(f"-p {name}: {exc}") from None
        _check(name, value, f"-p {name}:={text}")
        if name in DEMO_OWNED:
            option = DEMO_OWNED[name]
            raise ParamsError(f"-p {name}: the demo sets {name} itself" + (f" (use {option})" if option else ""))
        out[name] = value
    return out


def _check(name: str, value: Any, where: str) -> None:
    bad = unknown_keys([name])
    if bad:
        raise ParamsError(f"{where}: {bad[0]}")
    if name in BY_NAME:
        from input_design_ros.config import ConfigError, coerce  # the table's kinds, ranges, choices

        try:
            coerce(name, value)
        except ConfigError as exc:
            raise ParamsError(f"{where}: {exc}") from None


def _nest(flat: dict) -> dict:
    """Dotted names back into the nested form the shipped files use (a name that cannot nest,
    because a shorter one holds a value, stays dotted: rcl reads both)."""
    out: dict = {}
    for key, value in flat.items():
        *path, leaf = key.split(".")
        node = out
        for part in path:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                node = None
                break
            node = child
        if node is None or isinstance(node.get(leaf), dict):
            out[key] = value
        else:
            node[leaf] = value
    return out


_MISSING = object()


def read_params(path: Path) -> dict[str, dict[str, Any]]:
    """A ROS params file as {section: {dotted name: value}}, every key checked against the table
    (as ``--config`` is: :func:`input_design_ros.config.load_params`)."""
    from input_design_ros.config import flatten  # as --config flattens (config is heavy: lazily, as _check)

    path = Path(path)
    try:
        doc = yaml.load(path.read_text(), Loader=_RosYamlLoader)
    except OSError as exc:
        raise ParamsError(f"cannot read params file {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise ParamsError(f"params file {path} is not valid YAML: {str(exc).splitlines()[0]}") from None
    if not isinstance(doc, dict) or not doc:
        raise ParamsError(f"params file {path} must map node names ('/**:', 'planner:') to ros__parameters")
    sections: dict[str, dict[str, Any]] = {}
    for key, section in doc.items():
        body = section.get("ros__parameters", _MISSING) if isinstance(section, dict) else _MISSING
        if body is _MISSING or not isinstance(body or {}, dict):
            raise ParamsError(f"params file {path}: section '{key}' needs a 'ros__parameters:' mapping")
        flat: dict[str, Any] = {}
        flatten("", body or {}, flat)
        for name, value in flat.items():
            _check(name, value, f"params file {path}, section '{key}'")
        sections[str(key)] = flat
    return sections


def flight_params(source: Path, overrides: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The params of a flight: ``source``'s sections with ``overrides`` applied as ROS applies
    ``-p`` (to every node): set in the ``/**`` section and in every node section that sets them."""
    sections = {name: dict(flat) for name, flat in read_params(source).items()}
    if "/**" not in sections:
        sections = {"/**": {}, **sections}
    for name, value in overrides.items():
        for section, flat in sections.items():
            if section == "/**" or name in flat:
                flat[name] = value
    return sections


def file_value(sections: dict[str, dict[str, Any]], name: str, node: str):
    """What ``node`` reads for ``name`` from these sections (its own section over the wildcard;
    None when unset)."""
    for section in (node, "/" + node, "/**"):
        if name in sections.get(section, {}):
            return sections[section][name]
    return None


def write_params(path: Path, sections: dict[str, dict[str, Any]], header: str = "") -> Path:
    """``sections`` as a ROS params file (``/**: ros__parameters:``, nested keys)."""
    doc = {name: {"ros__parameters": _nest(flat)} for name, flat in sections.items()}
    text = "".join(f"# {line}\n" for line in header.splitlines())
    text += yaml.dump(doc, Dumper=_ParamsDumper, sort_keys=False, default_flow_style=False, width=120)
    Path(path).write_text(text)
    return Path(path)

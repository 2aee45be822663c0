"""nodes/demo_graph.py: the demo's plants, one table named by one option, each with its params file;
the flight's params file from a params file and ``-p name:=value`` overrides, checked as ``--config`` is."""

import pytest
import yaml

from input_design_ros.nodes.demo_graph import (
    DEMO_PLANTS,
    DemoPlant,
    ParamsError,
    config_path,
    file_value,
    flight_params,
    parse_overrides,
    read_params,
    ros_value,
    write_params,
)


def test_the_demo_names_its_plant_with_one_option_from_one_table():
    from input_design_ros.cli.main import build_parser

    parser = build_parser()
    assert parser.parse_args(["demo", "--plant", "linear_field"]).aircraft == "linear_field"
    assert parser.parse_args(["demo", "--aircraft", "f16"]).aircraft == "f16"  # the older name
    with pytest.raises(SystemExit):
        parser.parse_args(["demo", "--plant", "zeppelin"])
    for name in DEMO_PLANTS:
        assert config_path(name).exists()
        read_params(config_path(name))  # every key known to the table, every value of its kind
    field = config_path("linear_field").read_text()
    assert "field_shape: [160, 320]" in field and "model: dmdc" in field
    assert DEMO_PLANTS["unstable"] == DemoPlant("unstable.yaml", 60.0)


def test_p_values_are_parsed_as_ros_parses_them():
    assert ros_value("40") == 40 and ros_value("6.5") == 6.5 and ros_value("-2") == -2
    assert ros_value("1e-3") == 0.001 and ros_value("2E4") == 20000.0  # YAML 1.1 alone: strings
    assert ros_value("true") is True and ros_value("false") is False
    assert ros_value("sdp") == "sdp" and ros_value("'40'") == "40"
    assert ros_value("[0.1,0.2]") == [0.1, 0.2] and ros_value("[phi, theta]") == ["phi", "theta"]
    assert ros_value("2026-12-22") == "2026-12-22"  # rcl has no dates
    assert ros_value("") == ""
    got = parse_overrides(["horizon_steps:=40", "plant.turbulence.severity:=6", "x_max:=[0.1,0.2]",
                           "horizon_steps:=41"])
    assert got == {"horizon_steps": 41, "plant.turbulence.severity": 6, "x_max": [0.1, 0.2]}  # the last wins


@pytest.mark.parametrize("item, message", [
    ("horizon_step:=40", "-p horizon_step:=40: unknown parameter 'horizon_step' (did you mean 'horizon_steps'?)"),
    ("horizon_steps:=abc", "horizon_steps must be an integer, got 'abc'"),
    ("method:=sdpp", "method must be one of"),
    ("horizon_steps=40", "expected name:=value"),
    ("x_max:=[0.1,", "-p x_max: not a YAML value"),
    ("bag_path:=/tmp/b", "the demo sets bag_path itself (use --out)"),
    ("use_sim_time:=true", "(use --fast)"),
])
def test_a_p_mistake_is_one_line_naming_the_key(item, message):
    with pytest.raises(ParamsError) as err:
        parse_overrides([item])
    assert message in str(err.value) and "\n" not in str(err.value)


def test_overrides_land_in_every_section_that_sets_them_nested_as_the_shipped_files(tmp_path):
    source = tmp_path / "mine.yaml"
    source.write_text("planner:\n  ros__parameters:\n    horizon_steps: 20\n    method: lp\n"
                      "/**:\n  ros__parameters:\n    plant: {kind: example}\n    u_min: [-1, -1]\n"
                      "    initial_flight.seconds: 4.0\n")
    sections = flight_params(source, parse_overrides(["horizon_steps:=40", "plant.noise_std:=0.02"]))
    written = write_params(tmp_path / "params.yaml", sections, "what was flown\nline two")
    text = written.read_text()
    assert text.startswith("# what was flown\n# line two\n")
    doc = yaml.safe_load(text)
    assert list(doc) == ["planner", "/**"]  # the file's order kept: a node's section over the wildcard
    wildcard = doc["/**"]["ros__parameters"]
    assert wildcard["plant"] == {"kind": "example", "noise_std": 0.02}
    assert wildcard["initial_flight"] == {"seconds": 4.0} and wildcard["u_min"] == [-1, -1]
    assert wildcard["horizon_steps"] == 40
    assert doc["planner"]["ros__parameters"] == {"horizon_steps": 40, "method": "lp"}  # -p wins here too
    assert "u_min: [-1, -1]" in text  # lists on one line, as the shipped files
    assert read_params(written) == sections  # what the nodes read back is what was merged
    assert file_value(sections, "method", "planner") == "lp" and file_value(sections, "seed", "planner") is None


def test_a_shipped_file_gains_a_wildcard_section_only_when_it_has_none(tmp_path):
    sections = flight_params(config_path("linear"), {"horizon_steps": 25})
    assert list(sections) == ["/**"] and sections["/**"]["horizon_steps"] == 25
    assert sections["/**"]["plant.kind"] == "example"
    only_planner = tmp_path / "p.yaml"
    only_planner.write_text("planner:\n  ros__parameters:\n    horizon_steps: 20\n")
    assert list(flight_params(only_planner, {"seed": 3})) == ["/**", "planner"]


@pytest.mark.parametrize("content, message", [
    ("/**:\n  ros__parameters:\n    horizon_step: 4\n", "section '/**': unknown parameter 'horizon_step' "
                                                        "(did you mean 'horizon_steps'?)"),
    ("/**:\n  ros__parameters:\n    f_max_hz: fast\n", "f_max_hz must be a number"),
    ("/**:\n  horizon_steps: 4\n", "section '/**' needs a 'ros__parameters:' mapping"),
    ("- 1\n", "must map node names"),
    ("/**: [\n", "is not valid YAML"),
])
def test_a_params_file_mistake_is_one_line_naming_the_file_and_key(tmp_path, content, message):
    path = tmp_path / "bad.yaml"
    path.write_text(content)
    with pytest.raises(ParamsError) as err:
        read_params(path)
    assert message in str(err.value) and str(path) in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(ParamsError, match="cannot read params file"):
        read_params(tmp_path / "missing.yaml")

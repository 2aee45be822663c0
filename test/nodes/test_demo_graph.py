"""nodes/demo_graph.py: the demo's plants, one table named by one option, each with its params file."""

import pytest


def test_the_demo_names_its_plant_with_one_option_from_one_table():
    from input_design_ros.cli.main import build_parser
    from input_design_ros.nodes.demo_graph import DEMO_PLANTS, config_path

    parser = build_parser()
    assert parser.parse_args(["demo", "--plant", "linear_field"]).aircraft == "linear_field"
    assert parser.parse_args(["demo", "--aircraft", "f16"]).aircraft == "f16"  # the older name
    with pytest.raises(SystemExit):
        parser.parse_args(["demo", "--plant", "zeppelin"])
    for name in DEMO_PLANTS:
        assert config_path(name).exists()
    field = config_path("linear_field").read_text()
    assert "field_shape: [160, 320]" in field and "model: dmdc" in field

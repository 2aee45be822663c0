"""The ROS 2 parameters file as the one config schema."""

import numpy as np
import pytest

from input_design_ros.config import ConfigError, load_params, plan_settings
from input_design_ros.parameters import CONFIG_DIR

NAMES = ["x1", "x2", "v1", "v2"]
CONTROLS = ["f1", "f2"]


def write(tmp_path, text):
    p = tmp_path / "p.yaml"
    p.write_text(text)
    return p


def test_wildcard_and_node_sections_merge_like_ros(tmp_path):
    p = write(tmp_path, """
/**:
  ros__parameters:
    horizon_steps: 10
    beta: 1.0
    plant:
      kind: example
planner:
  ros__parameters:
    beta: 2.5
/other_node:
  ros__parameters:
    beta: 9.0
""")
    params = load_params(p, node="planner")
    assert params["horizon_steps"] == 10
    assert params["beta"] == 2.5  # the node's own section wins over '/**'
    assert params["plant.kind"] == "example"  # nested keys flatten as ROS does
    assert load_params(p, node="identifier")["beta"] == 1.0
    assert load_params(p, node="other_node")["beta"] == 9.0


def test_namespaced_wildcards(tmp_path):
    p = write(tmp_path, """
/**/planner:
  ros__parameters: {horizon_steps: 7}
""")
    assert load_params(p, node="planner", namespace="/uav1")["horizon_steps"] == 7
    with pytest.raises(ConfigError, match="no section for node 'identifier'"):
        load_params(p, node="identifier")


def test_shipped_example_config_validates():
    params = load_params(CONFIG_DIR / "example_planner.yaml")
    s = plan_settings(params, NAMES, CONTROLS)
    assert s.horizon_steps == 30 and s.trim_return == (0, 1)
    assert np.isinf(s.x_max[0]) and s.x_max[2] == 2.0


@pytest.mark.parametrize("text, message", [
    ("horizon_steps: 10\n    u_min: [-1, -1]\n    u_max: [1, 1]", "delta_max"),
    ("horizon_steps: 10\n    u_min: [-1]\n    u_max: [1, 1]\n    delta_max: [1, 1]", "u_min has 1 values"),
    ("horizon_steps: 10\n    u_min: [1, 1]\n    u_max: [-1, 1]\n    delta_max: [1, 1]", "u_min > u_max for f1"),
    ("horizon_steps: 1\n    u_min: [-1, -1]\n    u_max: [1, 1]\n    delta_max: [1, 1]", "horizon_steps must be >= 2"),
    ("horizon_steps: 10\n    u_min: [-1, -1]\n    u_max: [1, 1]\n    delta_max: [1, -1]", "delta_max must be >= 0"),
    ("horizon_steps: 10\n    u_min: [-1, -1]\n    u_max: [1, 1]\n    delta_max: [1, 1]\n    trim_return: [pitch]",
     "unknown state 'pitch'"),
    ("u_min: [-1, -1]\n    u_max: [1, 1]\n    delta_max: [1, 1]", "horizon_steps is required"),
    ("horizon_steps: 10\n    u_min: [-1, -1]\n    u_max: [1, 1]\n    delta_max: [1, 1]\n    sdp_init: magic",
     "sdp_init"),
])
def test_bad_values_name_the_field(tmp_path, text, message):
    p = write(tmp_path, f"/**:\n  ros__parameters:\n    dt: 0.1\n    {text}\n")
    with pytest.raises(ConfigError, match=message):
        plan_settings(load_params(p), NAMES, CONTROLS)


def test_unreadable_files(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_params(tmp_path / "missing.yaml")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_params(write(tmp_path, "a: [b"))
    with pytest.raises(ConfigError, match="ros__parameters"):
        load_params(write(tmp_path, "/**:\n  horizon_steps: 3\n"))


def test_the_rover_example_is_self_sufficient_for_identifier_and_planner():
    """config/rover.yaml drives a vehicle with no bridge: no plant_info ever comes, so the file
    alone must describe the signals and limits."""
    from input_design_ros.config import session_settings

    path = CONFIG_DIR / "rover.yaml"
    ident = session_settings(load_params(path, node="identifier"))
    assert ident.state_names == ("forward_speed", "lateral_speed", "yaw_rate") and ident.offset == "mean"
    params = load_params(path, node="planner")
    s = plan_settings(params, ident.state_names, ident.control_names)
    assert s.dt == 0.05 and s.horizon_steps == 60 and s.x_max[0] == 2.0


def test_unknown_keys_name_the_nearest_parameter(tmp_path):
    p = write(tmp_path, "/**:\n  ros__parameters:\n    u_mx: [1, 1]\n")
    with pytest.raises(ConfigError, match="unknown parameter 'u_mx' \\(did you mean 'u_max'\\?\\)"):
        load_params(p)


def test_integers_in_yaml_are_numbers_and_one_number_stands_for_every_signal(tmp_path):
    p = write(tmp_path, "/**:\n  ros__parameters:\n    dt: 1\n    horizon_steps: 10\n    u_min: -1\n"
                        "    u_max: [1, 2]\n    delta_max: 1\n")
    s = plan_settings(load_params(p), NAMES, CONTROLS)
    np.testing.assert_array_equal(s.u_min, [-1.0, -1.0])
    np.testing.assert_array_equal(s.delta_max, [1.0, 1.0])
    assert s.dt == 1.0


def test_x_envelope_is_read_from_the_params_file(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters:\n    horizon_steps: 10\n    u_min: [-1.0]\n    u_max: [1.0]\n"
                 "    delta_max: [0.5]\n    x_envelope: 1.5\n")
    assert plan_settings(load_params(f), ["x"], ["u"], dt=0.1).x_envelope == 1.5
    f.write_text(f.read_text().replace("1.5", "-1.0"))
    with pytest.raises(ConfigError, match="x_envelope"):
        plan_settings(load_params(f), ["x"], ["u"], dt=0.1)


def test_the_params_file_sets_the_bounds_about_the_start(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters:\n    horizon_steps: 10\n    u_min: [-1.0]\n    u_max: [1.0]\n"
                 "    u_amplitude: [0.2]\n    f_max_hz: 1.7\n    x_bounds: relative_to_last\n"
                 "    x_min: [-1.0]\n    x_max: [1.0]\n")
    ps = plan_settings(load_params(f), ["x"], ["u"], dt=1 / 15)
    assert ps.x_bounds_from_start and ps.u_amplitude.tolist() == [0.2]
    assert ps.delta_max[0] == pytest.approx(0.444 * 0.2, rel=0.01)  # from the amplitude, not the box
    f.write_text(f.read_text().replace("[0.2]", "[-0.2]"))
    with pytest.raises(ConfigError, match="u_amplitude"):
        plan_settings(load_params(f), ["x"], ["u"], dt=1 / 15)

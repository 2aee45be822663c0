"""Field plants and field messages: the linear field plant's exact truth, its plant_info, the
32FC1 image and Float32MultiArray conversions, and model auto."""

import numpy as np
import pytest

from input_design_ros.config import session_settings
from input_design_ros.fields import field_names, with_field_names
from input_design_ros.pairing import SignalMismatch, select
from input_design_ros.plants.base import PlantConfigError
from input_design_ros.plants.factory import make_plant, plant_info
from input_design_ros.session import DMDC, LEAST_SQUARES

LATENT = {"kind": "linear", "A": [[0.9, -0.2], [0.2, 0.9]], "B": [[1.0], [0.5]], "u_min": -1.0, "u_max": 1.0,
          "dt": 0.1}


def test_the_field_plant_is_its_latent_system_lifted_row_major():
    plant = make_plant(dict(LATENT, field_shape=[6, 9]))
    assert plant.field_shape == (6, 9) and len(plant.state_names) == 54
    M = plant.modes
    np.testing.assert_allclose(M.T @ M, np.eye(2), atol=1e-12)
    # Mode 1 varies along the columns only: row-major, each image row is the same cosine.
    assert np.allclose(M[:, 1].reshape(6, 9), M[:, 1].reshape(6, 9)[0])
    A, B = plant.truth()
    x = plant.reset()
    for u in (0.3, -1.0, 0.7):
        xn = plant.step([u])
        np.testing.assert_allclose(xn, M @ A @ M.T @ x + (M @ B)[:, 0] * u, atol=1e-12)
        x = xn
    assert plant.step([5.0]) is not None and plant.last_clamped  # limits hold for a field too


def test_plant_info_gives_the_shape_not_fifty_thousand_names():
    info = plant_info(make_plant(dict(LATENT, field_shape=[160, 320])))
    assert info["field_shape"] == [160, 320]
    assert "state_names" not in info and "x_trim" not in info
    assert info["control_names"] == ["u0"] and info["u_max"] == [1.0]
    params = with_field_names({"dt": 0.1}, info)
    assert len(params["state_names"]) == 51200 and params["state_names"][-1] == "f51199"
    assert with_field_names({"state_names": ["a"]}, info)["state_names"] == ["a"]  # the file wins


@pytest.mark.parametrize("extra, match", [
    ({"field_shape": [0, 4]}, "positive"),
    ({"field_shape": "big"}, "rows, cols"),
    ({"field_shape": [1, 1]}, "fewer values"),
    ({"field_shape": [4, 4], "x0": [0.0] * 16}, "plant.x0"),
])
def test_bad_field_configs_say_what_to_fix(extra, match):
    with pytest.raises(PlantConfigError, match=match):
        make_plant(dict(LATENT, **extra))


def test_model_auto_is_dmdc_for_fields_only():
    small = session_settings({"state_names": ["a", "b"], "control_names": ["u"], "dt": 0.1})
    field = session_settings({"state_names": list(field_names((40, 80))), "control_names": ["u"], "dt": 0.1})
    assert small.model == LEAST_SQUARES and field.model == DMDC


def test_an_unnamed_field_is_taken_by_size():
    np.testing.assert_array_equal(select(None, np.arange(6.0), field_names((2, 3))), np.arange(6.0))
    with pytest.raises(SignalMismatch, match="5 values for 6"):
        select(None, np.arange(5.0), field_names((2, 3)))


def test_image_and_array_round_trips():
    from input_design_ros.nodes import messages as M

    field = np.arange(12.0).reshape(3, 4) / 7.0
    img = M.field_image(1_500_000_000, field)
    assert (img.encoding, img.height, img.width, img.step, len(img.data)) == ("32FC1", 3, 4, 16, 48)
    stamp, back = M.image_field(img)
    assert stamp == 1_500_000_000
    np.testing.assert_array_equal(back, field.astype(np.float32))
    # A big-endian image with padded rows, as another publisher may send it.
    padded = np.zeros((3, 6), ">f4")
    padded[:, :4] = field
    img.is_bigendian, img.step, img.data = 1, 24, padded.tobytes()
    np.testing.assert_array_equal(M.image_field(img)[1], field.astype(np.float32))
    img.encoding = "mono8"
    with pytest.raises(ValueError, match="32FC1"):
        M.image_field(img)
    np.testing.assert_array_equal(M.array_field(M.field_array(field)), field.astype(np.float32))
    arr = M.field_array(field)
    arr.layout.dim[0].size = 5
    with pytest.raises(ValueError, match="do not match"):
        M.array_field(arr)


def test_a_foreign_message_is_rejected_in_one_line():
    with pytest.raises(SignalMismatch) as err:
        select(["x1", "x2"], [1.0, 2.0], field_names((160, 320)))
    assert len(str(err.value)) < 200 and "51200 names" in str(err.value)


def test_the_demo_names_its_plant_with_one_option_from_one_table():
    from input_design_ros.cli import build_parser
    from input_design_ros.graph import DEMO_PLANTS, config_path

    parser = build_parser()
    assert parser.parse_args(["demo", "--plant", "linear_field"]).aircraft == "linear_field"
    assert parser.parse_args(["demo", "--aircraft", "f16"]).aircraft == "f16"  # the older name
    with pytest.raises(SystemExit):
        parser.parse_args(["demo", "--plant", "zeppelin"])
    for name in DEMO_PLANTS:
        assert config_path(name).exists()
    field = config_path("linear_field").read_text()
    assert "field_shape: [160, 320]" in field and "model: dmdc" in field

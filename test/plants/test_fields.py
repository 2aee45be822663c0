"""plants/fields.py: a field plant's plant_info gives its shape, and the signal names follow from it."""

from support.fields import LATENT

from input_design_ros.plants.factory import make_plant, plant_info
from input_design_ros.plants.fields import with_field_names


def test_plant_info_gives_the_shape_not_fifty_thousand_names():
    info = plant_info(make_plant(dict(LATENT, field_shape=[160, 320])))
    assert info["field_shape"] == [160, 320]
    assert "state_names" not in info and "x_trim" not in info
    assert info["control_names"] == ["u0"] and info["u_max"] == [1.0]
    params = with_field_names({"dt": 0.1}, info)
    assert len(params["state_names"]) == 51200 and params["state_names"][-1] == "f51199"
    assert with_field_names({"state_names": ["a"]}, info)["state_names"] == ["a"]  # the file wins

"""A field plant through the graph: the bridge publishes its state as a 32FC1 image, the
identifier and planner run streaming DMDc on it and plan in reduced coordinates, every command
stays within its limits, and the recorder keeps the fields.  Real node processes over DDS on the
linear field plant (exact truth: a rank-6 latent system lifted into a 40 x 80 field)."""

from __future__ import annotations

import numpy as np
import pytest
from support.cli import cli
from support.ros_graph import DT_NS, Graph, joint_states, last_status, private_env

from input_design_ros.bag import BagReader, decode
from input_design_ros.bag.samples import recorded_models
from input_design_ros.config import command_limits, load_params, with_plant_info
from input_design_ros.design.slew import within
from input_design_ros.parameters import CONFIG_DIR
from input_design_ros.plants.linear import field_modes

pytestmark = pytest.mark.ros

FIELD = CONFIG_DIR / "linear_field.yaml"
SHAPE = (40, 80)  # 3,200 values: above model auto's 1000, small enough for a quick test
DURATION = 15.0  # 6 s initial flight, then 3 s epochs


@pytest.fixture(scope="module")
def field_flight(tmp_path_factory):
    folder = tmp_path_factory.mktemp("field")
    graph = Graph(private_env(folder), folder, params_file=FIELD)
    shape = f"[{SHAPE[0]}, {SHAPE[1]}]"
    try:
        graph.start("recorder", use_sim_time=True, bag_path=str(folder / "bag"))
        graph.start("identifier", use_sim_time=True, model="auto")
        graph.start("planner", use_sim_time=True, model="auto")
        graph.start("sim_bridge", mode="lockstep", duration_s=DURATION, wait_for_subscribers=3,
                    **{"plant.field_shape": shape})
        assert graph.wait("sim_bridge", 180) == 0, graph.log("sim_bridge")
        for name in ("planner", "identifier", "recorder"):
            assert graph.stop(name) == 0, graph.log(name)
        yield folder / "bag", graph
    finally:
        graph.close()


def test_the_field_goes_out_as_a_row_major_32fc1_image(field_flight):
    bag, _ = field_flight
    modes = field_modes(SHAPE, 6)
    images = []
    with BagReader(bag) as reader:
        for msg in reader.messages(topics=["/aircraft/field"]):
            images.append(decode(msg))
    # The recorder keeps up with a lockstep flight unless the machine is very loaded: most of them.
    assert int(round(DURATION / 0.1)) + 1 >= len(images) > 100
    img = images[-1]
    assert (img.encoding, img.height, img.width, img.step, img.is_bigendian) == ("32FC1", 40, 80, 320, 0)
    x = np.frombuffer(bytes(img.data), dtype="<f4").astype(float)
    # Row-major: the field lies in the span of the plant's modes (transposed, it would not).
    resid = x - modes @ (modes.T @ x)
    assert np.linalg.norm(resid) < 1e-5 * np.linalg.norm(x)
    with BagReader(bag) as reader:
        assert "/aircraft/state" not in {t.name for t in reader.topics}  # no 3,200-name JointState


def test_the_reduced_model_has_the_true_eigenvalues(field_flight):
    bag, graph = field_flight
    assert "by dmdc" in graph.log("identifier")
    # input_design/model is latched (depth 1): a recorder behind a burst keeps the newest, and
    # the last one recorded is the identifier's final model (it stops after the bridge and planner).
    models = recorded_models(bag)
    assert models
    theta = models[-1][1]
    k = theta.shape[0]
    assert (k, theta.shape[1]) == (6, 7)  # six modes: the latent rank, found from the field alone
    A_true = np.asarray(load_params(FIELD, "sim_bridge")["plant.A"], float).reshape(6, 6)
    # Eigenvalues do not depend on the reduced basis: compare them directly (90 samples, noise 0.01).
    got = np.sort_complex(np.linalg.eigvals(theta[:, :k]))
    want = np.sort_complex(np.linalg.eigvals(A_true))
    assert np.max(np.abs(got - want)) < 0.05
    ident = last_status(bag, "input_design: identifier")
    assert int(ident["modes"]) == 6 and float(ident["energy"]) > 0.999 and ident["rejected"] == "0"


def test_planned_rotation_commands_stay_within_limits_and_uncertainty_falls(field_flight):
    bag, graph = field_flight
    applied = {stamp: u for stamp, _, u in joint_states(bag, "/aircraft/applied_controls")}
    commands = [c for c in joint_states(bag, "/aircraft/controls") if c[2].size]
    assert len(commands) > 50
    info = {"u_min": [-1.0], "u_max": [1.0]}
    lo, hi, delta = command_limits(with_plant_info(load_params(FIELD, "planner"), info), ["rotation"], 0.1)
    for stamp, names, u in commands:
        assert names == ["rotation"]
        assert within(u, applied.get(stamp - DT_NS), lo, hi, delta), (stamp, u)
    bridge = last_status(bag, "input_design: sim_bridge")
    assert int(bridge["commands_outside_limits"]) == 0 and int(bridge["watchdog_takeovers"]) == 0
    epochs = joint_states(bag, "/input_design/epoch")
    assert len(epochs) >= 2, graph.log("planner")
    gamma = [dict(zip(names, v))["trace_gamma"] for _, names, v in epochs]
    assert gamma[-1] < gamma[0]


def test_the_field_bag_is_identified_offline_as_the_identifier_did_live(field_flight):
    """The bag path reads the images through the same pairing and session: the same six modes,
    the true eigenvalues, and the live identifier's final model (its last sample or so apart)."""
    import json

    from input_design_ros.bag.samples import read_samples

    bag, _ = field_flight
    got = read_samples(bag, load_params(FIELD, "identifier"))
    est = got.session.estimate()
    assert est.reduction is not None and est.A.shape == (6, 6) and got.rejected_fields == 0
    assert got.session.settings.n == SHAPE[0] * SHAPE[1]
    A_true = np.asarray(load_params(FIELD, "sim_bridge")["plant.A"], float).reshape(6, 6)
    offline = np.sort_complex(np.linalg.eigvals(est.A))
    assert np.max(np.abs(offline - np.sort_complex(np.linalg.eigvals(A_true)))) < 0.05
    live = recorded_models(bag)[-1][1]
    assert np.max(np.abs(offline - np.sort_complex(np.linalg.eigvals(live[:, :6])))) < 0.02
    done = cli("identify", bag, "--json")
    out = json.loads(done.stdout)
    assert np.array(out["A"]).shape == (6, 6) and out["pairing"]

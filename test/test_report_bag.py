"""input_design_ros.report_bag: the report of a recorded flight, and the Foxglove layout.

The bags are written here without the ROS graph: the example two-mass plant flown as the bridge
and planner fly it (an initial segment under released commands, then epochs of planned inputs),
every message serialized by rclpy into a BagWriter bag, with the identifier's figures from the
same session the nodes use. Truths are the known plant and read_samples, never the report itself.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from input_design_ros.bag import BagError, BagWriter
from input_design_ros.bag.samples import read_samples
from input_design_ros.examples import CONTROL_NAMES, DT, STATE_NAMES, example_plant, two_mass_model
from input_design_ros.nodes import messages as M
from input_design_ros.plants.factory import plant_info
from input_design_ros.report_bag import FIGURES, one_step_prediction, write_report
from input_design_ros.session import IdentificationSession, SessionSettings

DT_NS = int(round(DT * 1e9))
MIN_SAMPLES = 60
LAYOUT = Path(__file__).resolve().parents[1] / "config" / "foxglove_layout.json"

TYPES = {
    "/" + M.STATE: "sensor_msgs/msg/JointState", "/" + M.APPLIED: "sensor_msgs/msg/JointState",
    "/" + M.COMMANDS: "sensor_msgs/msg/JointState", "/" + M.PLANT_INFO: "std_msgs/msg/String",
    "/" + M.PLAN: "trajectory_msgs/msg/JointTrajectory", "/" + M.PREDICTED: "trajectory_msgs/msg/JointTrajectory",
    "/" + M.EPOCH: "sensor_msgs/msg/JointState", "/" + M.UNCERTAINTY: "sensor_msgs/msg/JointState",
    M.DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
}


def fly(path: Path, seconds: float = 20.0, initial_s: float = 6.0, horizon: int = 30, noise: float = 0.01,
        planner: bool = True, state: bool = True, with_plant_info: bool = True, seed: int = 0,
        latency_s: float = 0.0, **writer) -> dict:
    """Write the bag of one flight of the example plant; returns what went in (truth, X, U).
    ``latency_s``: states and applied inputs are logged up to that much after their stamps
    (uniform), as a recorder receiving them over a network would."""
    jitter = np.random.default_rng(seed + 11)
    plant = example_plant(seed, noise_std=noise)
    rng = np.random.default_rng(seed + 7)
    info = plant_info(plant)
    settings = SessionSettings(STATE_NAMES, CONTROL_NAMES, DT, x_trim=np.zeros(4), u_trim=np.zeros(2),
                               min_samples=MIN_SAMPLES)
    live = IdentificationSession(settings)  # the identifier, sample for sample
    steps, first_plan = int(round(seconds / DT)), int(round(initial_s / DT))
    topics = [t for t in TYPES if (state or t != "/" + M.STATE) and (with_plant_info or t != "/" + M.PLANT_INFO)
              and (planner or t in ("/" + M.STATE, "/" + M.APPLIED, "/" + M.PLANT_INFO))]
    X, U, plan, epochs = [], [], None, 0
    with BagWriter(path, **writer) as bag:
        for t in topics:
            bag.add_topic(t, TYPES[t])

        def put(topic, msg, log_ns):
            if topic in ("/" + M.STATE, "/" + M.APPLIED):
                log_ns += int(jitter.uniform(0.0, latency_s) * 1e9)
            if topic in topics:
                bag.write(topic, serialize_message(msg), log_ns)

        put("/" + M.PLANT_INFO, M.yaml_string({**info, "mode": "lockstep"}), 0)
        x = plant.reset()
        held = rng.uniform(-0.3, 0.3, 2)
        for k in range(steps + 1):
            s = k * DT_NS
            put("/" + M.STATE, M.joint_state(s, STATE_NAMES, x), s)
            X.append(x)
            if k == steps:
                break
            if k < first_plan:
                if k % 5 == 0:
                    held = rng.uniform(-0.3, 0.3, 2)
                u = held
                put("/" + M.COMMANDS, M.joint_state(s, CONTROL_NAMES, None), s)
            else:
                i = (k - first_plan) % horizon
                if i == 0:
                    plan = rng.choice([-0.8, 0.8], size=(horizon, 2))
                    est = live.estimate()
                    A, B = two_mass_model()
                    pred = [x]
                    for row in plan:
                        pred.append(A @ pred[-1] + B @ row)
                    put("/" + M.PLAN, M.trajectory(s, CONTROL_NAMES, plan, DT), s + 1000)
                    put("/" + M.PREDICTED, M.trajectory(s, STATE_NAMES, np.array(pred), DT), s + 1000)
                    put("/" + M.EPOCH, M.figures(s, {
                        "epoch": epochs, "solve_time_s": 0.01 * (epochs + 1), "iterations": 3,
                        "predicted_trace_gamma": 0.5 * est.trace_gamma, "trace_gamma": est.trace_gamma,
                        "rmse": est.rmse, "samples": est.samples, "late_samples": 0}), s + 1000)
                    put(M.DIAGNOSTICS, M.diagnostics(s, "input_design: planner", M.OK, "streaming",
                                                     {"epoch": epochs, "method": "sdp", "status": "optimal"}),
                        s + 1000)
                    epochs += 1
                u = plan[i]
                put("/" + M.COMMANDS, M.joint_state(s, CONTROL_NAMES, u), s + 2000)
            put("/" + M.APPLIED, M.joint_state(s, CONTROL_NAMES, u), s + 3000)
            U.append(np.array(u, float))
            x_next = plant.step(u)
            live.add(x, u, x_next, s)
            est, _ = live.try_estimate()
            if est is not None:
                put("/" + M.UNCERTAINTY, M.figures(s, {"trace_gamma": est.trace_gamma, "trace_cov": est.trace_cov,
                                                       "rmse": est.rmse, "sigma2": est.sigma2,
                                                       "samples": est.samples, "rank": est.rank}),
                    s + DT_NS)
            x = x_next
        put(M.DIAGNOSTICS, M.diagnostics(steps * DT_NS, "input_design: sim_bridge", M.OK, "flying",
                                         {"samples": steps, "commands_outside_limits": 2,
                                          "watchdog_takeovers": 1, "commands_rejected": 0}), steps * DT_NS + 1)
    return {"X": np.array(X).T, "U": np.array(U).T, "live": live, "truth": two_mass_model(), "epochs": epochs}


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    root = tmp_path_factory.mktemp("report")
    made = fly(root / "bag")
    params = {"min_samples": MIN_SAMPLES}
    return root, made, params, write_report(root / "bag", root / "out", params)


def test_report_writes_readable_figures_and_summary(flight):
    root, made, _, r = flight
    import matplotlib.image

    for name in FIGURES:
        path = Path(r["files"][name])
        assert path == root / "out" / f"{name}.png" and path.stat().st_size > 20_000
        image = matplotlib.image.imread(path)
        assert image.shape[0] > 400 and image.shape[1] > 600 and float(image[..., :3].std()) > 0.05
    text = Path(r["files"]["summary"]).read_text()
    for name in FIGURES:
        assert f"]({name}.png)" in text
    for heading in ("## Plant", "## Epochs", "## Identification (final)", "## Prediction by the final model"):
        assert heading in text
    assert "/aircraft/state" in text and "x1, x2, v1, v2" in text
    # Five epochs of 30 samples from 6 s; the last one was cut by the end of the flight at 20 s.
    assert [e["start_s"] for e in r["epochs"]] == pytest.approx([6.0, 9.0, 12.0, 15.0, 18.0])
    assert [e["samples_flown"] for e in r["epochs"]] == [30, 30, 30, 30, 20]
    assert [e["method"] for e in r["epochs"]] == ["sdp"] * 5
    assert r["solve_times_s"] == pytest.approx([0.01, 0.02, 0.03, 0.04, 0.05])
    assert r["epochs"][-1]["achieved_trace_gamma"] is None and r["epochs"][0]["achieved_trace_gamma"] > 0
    assert "epoch 4 (t = 18.0 s) flew 20 of its 30 planned samples (the flight ended)" in text
    assert r["commands_outside_limits"] == 2 and r["watchdog_takeovers"] == 1
    assert "commands outside limits: 2" in text
    assert r["samples"]["samples"] == 200 and r["rejected_samples"] == 0 and r["paired_samples"] == 200
    assert r["planned_vs_applied"]["planned_samples"] == 150
    assert r["planned_vs_applied"]["not_flown"] == 10
    assert max(r["planned_vs_applied"]["max_abs_difference"].values()) == 0.0
    assert not r["truncated"] and "truncated" not in text
    json.dumps(r)  # plain values only


def test_final_figures_are_the_identifier_path(flight):
    root, made, params, r = flight
    est = read_samples(root / "bag", params).session.estimate()
    assert r["trace_gamma"] == est.trace_gamma and r["rmse"] == est.rmse
    assert r["final"]["samples"] == 200
    assert f"{est.trace_gamma:.6g}" in Path(r["files"]["summary"]).read_text()
    # What the live identifier (the session the flight fed) had published last.
    assert r["live_final"]["trace_gamma"] == pytest.approx(made["live"].estimate().trace_gamma, rel=1e-12)


def test_min_samples_defaults_to_the_identifiers(flight, tmp_path):
    root, made, _, _ = flight
    r = write_report(root / "bag", tmp_path / "out")
    assert r["params"]["min_samples"] == MIN_SAMPLES  # from the first published fit
    assert r["trace_gamma"] == pytest.approx(made["live"].estimate().trace_gamma, rel=1e-12)
    assert r["trace_gamma"] == read_samples(root / "bag", {"min_samples": MIN_SAMPLES}).session.estimate().trace_gamma
    assert read_samples(root / "bag").session.estimate().trace_gamma != r["trace_gamma"]  # default 50 differs


def test_prediction_errors_are_those_of_the_model(flight):
    root, made, params, r = flight
    session = read_samples(root / "bag", params).session
    est, data = session.estimate(), session.data()
    X, U = data["X"], data["U"]
    steps = np.stack([session.predict(X[:, t], U[:, t:t + 1].T)[1] for t in range(X.shape[1])], axis=1)
    assert np.allclose(one_step_prediction(est, X, U), steps, rtol=1e-12, atol=1e-12)
    rms = np.sqrt(np.mean((data["Xnext"] - steps) ** 2, axis=1))
    assert [r["prediction"]["one_step_rms"][n] for n in STATE_NAMES] == pytest.approx(rms, rel=1e-9)
    assert r["prediction"]["windows"] == 5 and r["prediction"]["multi_steps"] == 4 * 30 + 20
    # Process noise 0.01 per step: the one-step error of a good model is about that.
    assert all(0.003 < v < 0.03 for v in rms)


def test_true_model_predicts_a_noise_free_flight(tmp_path):
    made = fly(tmp_path / "bag", noise=0.0)
    A, B = made["truth"]
    X, U = made["X"], made["U"]
    assert np.allclose(X[:, 1:], A @ X[:, :-1] + B @ U, atol=1e-12)  # the bag carries the plant's flight
    r = write_report(tmp_path / "bag", tmp_path / "out", {"min_samples": MIN_SAMPLES})
    est = read_samples(tmp_path / "bag", {"min_samples": MIN_SAMPLES}).session.estimate()
    assert np.allclose(est.A, A, atol=1e-8) and np.allclose(est.B, B, atol=1e-8)  # identified = the truth
    pr = r["prediction"]
    for name in STATE_NAMES:
        assert pr["one_step_rms"][name] < 1e-9 * pr["range"][name]
        assert pr["multi_step_rms"][name] < 1e-7 * pr["range"][name]
    for name in FIGURES:
        assert Path(r["files"][name]).stat().st_size > 10_000


def test_samples_pair_by_header_stamp_not_by_receive_time(tmp_path):
    """Receive times jittered by up to 0.6 sample (beyond the pairing tolerance) must not
    matter: samples are paired on the stamps the bridge put in the headers."""
    made = fly(tmp_path / "bag", noise=0.0, latency_s=0.6 * DT)
    A, B = made["truth"]
    got = read_samples(tmp_path / "bag", {"min_samples": MIN_SAMPLES})
    assert got.counts["samples"] == made["U"].shape[1]
    assert got.stamps_ns == [k * DT_NS for k in range(made["X"].shape[1])]
    est = got.session.estimate()
    assert np.allclose(est.A, A, atol=1e-8) and np.allclose(est.B, B, atol=1e-8)


def test_bag_without_states_is_refused(tmp_path):
    fly(tmp_path / "bag", state=False)
    with pytest.raises(BagError) as err:
        write_report(tmp_path / "bag", tmp_path / "out")
    message = str(err.value)
    assert "no messages on /aircraft/state" in message and "\n" not in message
    assert "/aircraft/applied_controls" in message  # says what the bag does hold
    assert not (tmp_path / "out").exists()


def test_bag_without_planner_or_plant_info(tmp_path):
    fly(tmp_path / "bag", seconds=12.0, planner=False, with_plant_info=False)
    r = write_report(tmp_path / "bag", tmp_path / "out", {"min_samples": MIN_SAMPLES})
    assert r["state_names"] == list(STATE_NAMES) and r["control_names"] == list(CONTROL_NAMES)
    assert r["dt"] == pytest.approx(DT) and r["plant"] is None and r["epochs"] == []
    assert r["final"]["samples"] == 120 and r["live_final"] is None
    assert "windows of" in r["prediction"]["window_kind"] and r["prediction"]["windows"] >= 2
    text = Path(r["files"]["summary"]).read_text()
    assert "No epochs" in text and "no `/aircraft/plant_info`" in text
    for name in FIGURES:
        assert Path(r["files"][name]).stat().st_size > 10_000


def test_truncated_bag_is_reported(tmp_path):
    fly(tmp_path / "bag", chunk_size=4096)
    mcap = tmp_path / "bag" / "bag_0.mcap"
    (tmp_path / "bag" / "metadata.yaml").unlink()
    data = mcap.read_bytes()
    mcap.write_bytes(data[: int(len(data) * 0.7)])  # a recorder killed mid-chunk, no summary
    r = write_report(tmp_path / "bag", tmp_path / "out", {"min_samples": MIN_SAMPLES})
    assert r["truncated"]
    assert 0 < r["samples"]["states"] < 201
    assert "**The bag is truncated**" in Path(r["files"]["summary"]).read_text()


# -- the Foxglove layout -------------------------------------------------------------------------------------------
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

"""experiments/scenarios.py: a scenario builds its plant with the plant factory (its errors one
line at the CLI) and flies the factory's initial flight."""

import numpy as np
import pytest
from support.plants import fly_stepwise

from input_design_ros.experiments.scenarios import Scenario
from input_design_ros.plants.factory import InitialFlight, PlantConfigError, make_stabilizer


def test_scenario_uses_the_factory_and_the_cli_reports_one_line(tmp_path, capsys):
    with pytest.raises(PlantConfigError, match="plant.kind"):
        Scenario("bad", {"plant.kind": "quadrotor"}).make_plant(0)
    from input_design_ros.cli.main import main

    path = tmp_path / "bad.yaml"
    path.write_text("/**:\n  ros__parameters:\n    plant:\n      kind: quadrotor\n")
    assert main(["experiment", str(path), "--runs", "1", "--jobs", "1", "--out", str(tmp_path / "out")]) == 2
    # (the progress bar, drawn before the run fails, may share the error's line: hence "in")
    errors = [ln for ln in capsys.readouterr().err.splitlines() if "input-design: error:" in ln]
    assert len(errors) == 1 and "plant.kind: 'quadrotor' is not a plant kind" in errors[0]


def test_scenario_flies_the_factory_flight():
    scenario = Scenario("example", {"plant.kind": "example", "initial_flight.seconds": 3.0,
                                    "initial_flight.excitation": 0.3})
    plant = scenario.make_plant(4)
    X, U = scenario.fly_initial(plant, 4)
    flight = InitialFlight(plant, 3.0, 0.3, 4, make_stabilizer(plant))
    X_step, U_step = fly_stepwise(plant, flight)
    np.testing.assert_array_equal(X, X_step)
    np.testing.assert_array_equal(U, U_step)

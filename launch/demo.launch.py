"""The demo graph in a real ROS 2 Jazzy install: the same nodes and parameters as `input-design demo`.

    ros2 launch input_design_ros demo.launch.py                       # c172, real time, 120 s
    ros2 launch input_design_ros demo.launch.py aircraft:=f16 fast:=true duration:=300 method:=sdp
    ros2 launch input_design_ros demo.launch.py aircraft:=c172 params_file:=my_flight_test.yaml

The node list comes from input_design_ros.nodes.demo_graph.demo_graph, which the `input-design demo`
command uses too, so the two cannot drift apart.  The flight ends when the bridge's
duration is over; launch then shuts the graph down (SIGINT to every node: the recorder closes
its bag with everything it received).
"""

from datetime import datetime
from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

ARGUMENTS = {
    "aircraft": ("c172", "the plant: c172, f16, linear, linear_field, cylinder, unstable (demo_graph.DEMO_PLANTS)"),
    "params_file": ("", "a params file instead of the plant's shipped one (input-design demo --params)"),
    "fast": ("false", "lockstep on /clock (as fast as the graph) instead of real time"),
    "duration": ("0", "simulated seconds (0: the aircraft's default)"),
    "method": ("", "planner or baseline (empty: the params file's)"),
    "seed": ("0", "seed of the plant's noise, the initial flight and the planner"),
    "out": ("", "output folder (default runs/<date-time>)"),
}


def _graph(context):
    from input_design_ros.nodes.demo_graph import DEMO_PLANTS, config_path, demo_graph

    arg = {name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS}
    aircraft = arg["aircraft"]
    duration = float(arg["duration"]) or DEMO_PLANTS[aircraft].duration_s
    out = Path(arg["out"] or Path("runs") / datetime.now().strftime("%Y%m%d-%H%M%S"))
    specs = demo_graph(out, arg["fast"].lower() == "true", duration, int(arg["seed"]), arg["method"] or None)
    params_file = arg["params_file"] or str(config_path(aircraft))
    nodes = [Node(package="input_design_ros", executable=spec.executable, name=spec.executable,
                  parameters=[params_file, spec.overrides], output="screen") for spec in specs]
    bridge = nodes[-1]
    end = RegisterEventHandler(OnProcessExit(target_action=bridge,
                                             on_exit=[EmitEvent(event=Shutdown(reason="the flight is over"))]))
    return [*nodes, end]


def generate_launch_description():
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=value, description=text)
          for name, (value, text) in ARGUMENTS.items()),
        OpaqueFunction(function=_graph),
    ])

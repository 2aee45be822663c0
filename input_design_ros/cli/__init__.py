"""`input-design`: the command line over the same core the ROS nodes use.

``main`` builds the parser and the file commands (identify, plan, params, example-data);
``demo``, ``experiment`` and ``bag`` add theirs; ``sources`` reads a file or a bag into a session.
``python -m input_design_ros.cli`` is the same command.
"""

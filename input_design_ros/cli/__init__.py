"""`input-design`: the command line over the same core the ROS nodes use.

``main`` builds the parser and the file commands (identify, plan, params, example-data);
``demo``, ``experiment`` and ``bag`` add theirs; ``sources`` reads a file or a bag into a session.
``entry`` is the console script's entry (a Ctrl-C during the imports exits quietly);
``python -m input_design_ros.cli`` is the same command.
"""

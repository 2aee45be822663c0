"""The ROS 2 nodes: thin adapters (messages <-> numpy, timers, parameters) over the core.

Only this package imports rclpy (and :mod:`input_design_ros.bag`'s ROS-typed parts).  One node
per module, each with ``main(args=None)``: ``sim_bridge``, ``identifier``, ``planner``,
``recorder``, ``replay``; ``messages`` holds every conversion and QoS choice; ``sample_stream``
turns state and input messages into the session's samples; ``ros_params`` declares the table's
parameters; ``runtime`` runs a node; ``monitor`` is the demo's listener; ``demo_graph`` (no ROS)
describes the demo's graph for ``input-design demo`` and the launch file.
"""

"""The ROS 2 nodes: thin adapters (messages <-> numpy, timers, parameters) over the core.

Only this package imports rclpy (and :mod:`input_design_ros.bag`'s ROS-typed parts).  One node
per module, each with ``main(args=None)``: ``sim_bridge``, ``identifier``, ``planner``,
``recorder``, ``replay``; ``messages`` holds every conversion and QoS choice.
"""

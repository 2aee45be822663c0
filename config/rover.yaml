# A vehicle that is not an aircraft: a skid-steer ground rover whose own driver publishes its
# state and executes wheel commands.  Only the identifier and the planner run (no sim_bridge):
#
#   ros2 run input_design_ros identifier --ros-args --params-file rover.yaml \
#     -r aircraft/state:=/rover/state -r aircraft/applied_controls:=/rover/wheels_applied
#   ros2 run input_design_ros planner --ros-args --params-file rover.yaml \
#     -r aircraft/state:=/rover/state -r aircraft/applied_controls:=/rover/wheels_applied \
#     -r aircraft/controls:=/rover/wheels_cmd
#
# What the rover's driver must do (docs/ros-interface.md, "Your own vehicle"):
#   /rover/state           sensor_msgs/JointState at 1/dt, names below, SI, stamped on a steady grid
#   /rover/wheels_applied  the torques actually applied over each sample, stamped with the sample
#                          they start at (or remap to /rover/wheels_cmd if it applies them as sent)
#   /rover/wheels_cmd      the planner's commands: hold each (zero-order hold) until the next;
#                          names with no values = release (the rover's own controller drives);
#                          fall back to that controller when commands stop (a watchdog)
/**:
  ros__parameters:
    state_names: [forward_speed, lateral_speed, yaw_rate]   # m/s, m/s, rad/s
    control_names: [left_torque, right_torque]               # N m
    dt: 0.05                                                 # 20 Hz
    scaling:
      offset: mean        # no known trim: identify deviations from the mean of the first samples
    min_samples: 400      # 20 s of the rover's own driving before the first fit
    u_min: [-4.0, -4.0]
    u_max: [4.0, 4.0]
    delta_max: [1.0, 1.0] # N m per sample: what the motor drivers can slew
    x_min: [-0.5, -0.3, -1.0]
    x_max: [2.0, 0.3, 1.0]
    beta: 1.96
    horizon_steps: 60     # 3 s epochs
    method: auto
    stale_after_s: 0.5
    seed: 0

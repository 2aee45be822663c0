# Built-in two-mass example (input_design_ros/plants/two_mass.py): a known linear plant, so the
# experiment and the tests can score against the exact truth.  States x1, x2 [m], v1, v2 [m/s];
# inputs f1, f2 [N].
/**:
  ros__parameters:
    plant:
      kind: example
      noise_std: 0.01
    initial_flight:
      seconds: 6.0
      excitation: 0.3
    horizon_steps: 30
    u_min: [-1.0, -1.0]
    u_max: [1.0, 1.0]
    f_max_hz: 1.0          # delta_max = mean step of a full-amplitude 1 Hz sine at 10 Hz
    method: sdp
    seed: 0
    min_samples: 60        # the nodes' first fit after the 6 s initial flight (10 Hz)

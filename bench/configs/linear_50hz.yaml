# bench/bench_graph.py: the built-in two-mass system (input_design_ros/plants/two_mass.py) re-discretised
# by zero-order hold at dt = 0.02 s (50 Hz): A, B = two_mass_model(0.02), flat row-major (the bench
# checks they still equal it).  States x1, x2 [m], v1, v2 [m/s]; inputs f1, f2 [N].
/**:
  ros__parameters:
    plant:
      kind: linear
      A: [0.998802649117084, 0.0003991080888923156, 0.019932144787337167, 2.6603026525162294e-06,
          0.00019975356714509664, 0.9998002198166159, 1.3301513262581153e-06, 0.019968698722230546,
          -0.1195902084213705, 0.03986162927202181, 0.9928230056808829, 0.00039870904349443827,
          0.019960717814272992, -0.019966038419578027, 0.00019935452174721913, 0.9968049150082813]
      B: [0.0001995606985059116, 6.654059753728742e-09, 6.654059753728746e-09, 9.989674575180953e-05,
          0.01993214478733717, 1.3301513262581151e-06, 1.330151326258115e-06, 0.009984349361115273]
      dt: 0.02
      u_min: [-1.0, -1.0]
      u_max: [1.0, 1.0]
      noise_std: 0.001
      state_names: [x1, x2, v1, v2]
      control_names: [f1, f2]
    initial_flight:
      seconds: 3.0
      excitation: 0.5
    horizon_steps: 50         # one epoch = 1 s at 50 Hz
    u_min: [-1.0, -1.0]
    u_max: [1.0, 1.0]
    f_max_hz: 2.0
    method: sdp
    seed: 0
    min_samples: 100

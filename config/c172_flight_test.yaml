# The C172 demo flown as a flight test (docs/flight-test.md): the same aircraft and plans as
# c172.yaml, plus a measured-state envelope about trim (a little wider than the plans' own
# state bounds), fades, and a stop rule.  Fly it with
#   ./run demo --params config/c172_flight_test.yaml [-p excitation:=additive]
#   [-p plant.turbulence.type:=milspec -p plant.turbulence.severity:=6]
/**:
  ros__parameters:
    plant:
      kind: jsbsim
      aircraft: c172p          # 1200 m, 55 m/s; states vt alpha beta phi theta p q r h (SI)
      design_rate_hz: 10.0
      integration_rate_hz: 120.0
    initial_flight:
      seconds: 50.0
      excitation: 0.5
    horizon_steps: 50
    f_max_hz: 1.5
    f_min_hz: 0.1
    x_bounds: relative_to_trim
    #        vt    alpha  beta  phi   theta  p     q     r     h
    x_min: [-.inf, -0.06, -0.06, -0.25, -0.12, -.inf, -.inf, -.inf, -.inf]
    x_max: [.inf,   0.06,  0.06,  0.25,  0.12,  .inf,  .inf,  .inf,  .inf]
    trim_return: [phi, theta]
    trim_return_tol: [0.05, 0.05]
    beta: 1.96
    validity_model: quadratic # scale each plan by the amplitude whose predicted sigma^2 tr W^-1 is least (docs/methods.md)
    method: auto
    seed: 0
    min_samples: 500          # the nodes' first fit: after the initial flight (its samples freeze the scaling)
    # -- flight test
    envelope:
      bounds: relative_to_trim
      #      vt     alpha  beta   phi    theta  p     q     r     h
      x_min: [-10.0, -0.08, -0.08, -0.35, -0.18, -.inf, -.inf, -.inf, -60.0]
      x_max: [10.0,   0.08,  0.08,  0.35,  0.18,  .inf,  .inf,  .inf,  60.0]
      rearm_s: 2.0
      predict_steps: 10
    fade_s: 2.0
    stop:
      trace_gamma: 8.0e-6     # ~85 s into a calm flight (seed 0); the time to it goes out each epoch
    abort:
      failed_epochs: 3
      residual_sigmas: 0.0    # off: the C172's flown residuals stay above 2 sigma (its nonlinearity)

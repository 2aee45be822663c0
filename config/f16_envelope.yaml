# F-16 (JSBSim f16, bare airframe) as config/f16.yaml, with the planners' states kept within the
# envelope of the initial flight (x_envelope: 1), where the linear model was fitted and holds:
# beyond it the one-step residual grows with the square of the amplitude (tools/residuals.py).
/**:
  ros__parameters:
    plant:
      kind: jsbsim
      aircraft: f16            # 3000 m, 150 m/s; states vt alpha beta phi theta p q r h (SI)
      design_rate_hz: 15.0
      integration_rate_hz: 120.0
    initial_flight:
      seconds: 250.0   # flown under an LQR stabiliser with held random excitation
      excitation: 0.5          # share of each input's limit
    horizon_steps: 105
    f_max_hz: 1.7              # delta_max = 0.444 x amplitude per step (the reference's rule)
    f_min_hz: 0.1
    x_bounds: relative_to_trim
    #        vt    alpha  beta  phi   theta  p     q     r     h
    x_min: [-.inf, -0.05, -0.05, -0.2, -0.1, -.inf, -.inf, -.inf, -.inf]
    x_max: [.inf,   0.05,  0.05,  0.2,  0.1,  .inf,  .inf,  .inf,  .inf]
    beta: 1.96
    x_envelope: 1.0          # states within the range the model was fitted on
    method: sdp
    ccp_max_iters: 10
    ccp_tol: 1.0e-3
    seed: 0
    min_samples: 3750          # the nodes' first fit: after the initial flight (its samples freeze the scaling)

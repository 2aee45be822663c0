# F-16 as the paper's reference code runs it (Section V.B; reference-notes): 300 s of initial data
# under a waypoint autopilot (14 legs of heading and +-1000 ft altitude changes, no added
# excitation), the reference's 13 states, every signal min-max scaled to [0, 1] over the flight,
# and each 7 s plan bounded about where it starts: surfaces +-1 deg and the throttle +-min(u, 0.5)
# of the last input, the states in a box about the last sample.  See docs/experiments.md, "F-16, paper-faithful".
/**:
  ros__parameters:
    plant:
      kind: jsbsim
      aircraft: f16            # 3000 m, 150 m/s, bare airframe (FBW bypassed)
      design_rate_hz: 15.0
      integration_rate_hz: 120.0
      # the reference's 13 (AeroBench) states; pn, pe [m] north/east of the start, pow = N2 [%]
      states: [vt, alpha, beta, phi, theta, psi, p, q, r, pn, pe, h, pow]
      u_max: [0.3, 0.3, 0.3, 1.0]   # the autopilot's authority; the plans' is u_amplitude
    initial_flight:
      seconds: 300.0
      excitation: 0.0
      autopilot: waypoints
      waypoints: 14
    scaling:
      offset: min              # min-max to [0, 1], as the reference
    horizon_steps: 105
    #            elevator aileron rudder throttle: +-1 deg of surface, throttle min(u, 0.5)
    u_amplitude: [0.0400, 0.076, 0.0333, 0.5]
    f_max_hz: 1.7              # slew 0.444 x amplitude per step (the reference's rule)
    f_min_hz: 0.1
    x_bounds: relative_to_last
    #  vt [m/s] alpha  beta   phi    theta  psi   p      q      r      pn    pe    h [m]  pow
    x_min: [-45.72, -0.1745, -0.1745, -0.5236, -0.5236, -.inf, -0.5236, -0.5236, -0.5236, -.inf, -.inf, -609.6, -.inf]
    x_max: [45.72, 0.3491, 0.1745, 0.5236, 0.5236, .inf, 0.5236, 0.5236, 0.5236, .inf, .inf, 609.6, .inf]
    beta: 1.96
    terminal_input_hold: true
    method: sdp
    ccp_tol: 1.0e-3
    seed: 0
    min_samples: 4500

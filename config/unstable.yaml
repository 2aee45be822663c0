# An open-loop unstable linear plant with exact truth (docs/plants.md#the-unstable-linear-plant):
# the longitudinal motion of an aircraft with relaxed static stability (pitch moment growing with
# alpha, M_alpha > 0), linearised about trim and discretised by zero-order hold at dt = 0.1 s.
# States (deviations from trim) vt [m/s], alpha [rad], q [rad/s], theta [rad]; inputs elevator,
# flap [rad] (deviations).  Eigenvalues per sample: 1.0472 (the diverging pitch mode: x e in
# 2.2 s), 0.7782 (the short period's stable root), 0.9957 +- 0.0183i (the phugoid).
# Open loop, the initial flight's excitation diverges within seconds, so it is flown under an
# LQR on the exact A, B (plant.stabilizer.type auto: an LQR because A is unstable).
/**:
  ros__parameters:
    plant:
      kind: linear
      dt: 0.1
      state_names: [vt, alpha, q, theta]
      control_names: [elevator, flap]
      A: [0.996966, 0.374381, -0.028977, -0.979517,
          -0.000189, 0.896307, 0.090353, 0.000094,
          -0.000020, 0.189735, 0.923449, 0.000007,
          -0.000001, 0.009810, 0.095957, 1.000000]
      B: [0.004858, -0.160510,
          -0.051556, -0.041657,
          -0.769129, 0.110244,
          -0.038942, 0.005668]
      noise_std: 0.001       # the model's own (white) process noise, state units
      u_min: [-0.1, -0.15]   # elevator +-5.7 deg, flap +-8.6 deg about trim
      u_max: [0.1, 0.15]
      stabilizer:
        type: auto           # an LQR: A's spectral radius is 1.047
        # Bryson's "a lot" per state: loose on vt, so the LQR does not spend its authority on the
        # slow airspeed drift (a full-authority vt correction pitches the aircraft out of its envelope)
        typical_deviation: [10.0, 0.03, 0.1, 0.05]
      # A coloured process disturbance outside the model (gust-like, for robustness runs):
      # disturbance:
      #   std: [0.05, 0.002, 0.005, 0.0]
      #   tau_s: 1.0
    initial_flight:
      seconds: 25.0          # under the LQR, with held random excitation on top
      excitation: 0.3
    horizon_steps: 30
    f_max_hz: 1.0            # delta_max = mean step of a full-amplitude 1 Hz sine at 10 Hz
    f_min_hz: 0.1
    x_bounds: relative_to_trim
    #        vt    alpha  q     theta
    x_min: [-3.0, -0.06, -0.2, -0.12]
    x_max: [3.0,   0.06,  0.2,  0.12]
    trim_return: [alpha, q, theta]   # each plan ends near trim: the next starts where it can recover
    trim_return_tol: [0.02, 0.05, 0.04]
    beta: 1.96
    method: auto
    seed: 0
    min_samples: 250         # the nodes' first fit: after the 25 s initial flight (10 Hz)

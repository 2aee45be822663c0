# A field plant with exact truth (plants/linear.py FieldLinearPlant): three damped oscillators
# (6 latent states, one input) seen as a 160 x 320 image (n = 51,200 values, row-major), the
# size of the cylinder wake's vorticity field, at dt = 0.1 s.  The field's dynamics are exactly
# rank 6, so the streaming DMDc identifier and the planner (reduced coordinates) can be scored
# against the truth.  `input-design demo --plant linear_field [--fast]`.
/**:
  ros__parameters:
    plant:
      kind: linear
      field_shape: [160, 320]
      dt: 0.1
      # Eigenvalues 0.97 e^{+-0.2i}, 0.95 e^{+-0.5i}, 0.9 e^{+-1.0i}: 2 x 2 rotation blocks, row-major.
      A: [0.950665, -0.192709, 0.0, 0.0, 0.0, 0.0,
          0.192709, 0.950665, 0.0, 0.0, 0.0, 0.0,
          0.0, 0.0, 0.833703, -0.455454, 0.0, 0.0,
          0.0, 0.0, 0.455454, 0.833703, 0.0, 0.0,
          0.0, 0.0, 0.0, 0.0, 0.486272, -0.757324,
          0.0, 0.0, 0.0, 0.0, 0.757324, 0.486272]
      B: [1.0, 0.0, 0.6, 0.3, 0.4, -0.2]
      noise_std: 0.01       # latent process noise: the field stays exactly rank 6
      u_min: -1.0
      u_max: 1.0
      control_names: [rotation]
    initial_flight:
      seconds: 6.0
      excitation: 0.5
    model: dmdc
    dmdc:
      energy: 0.9999
      max_rank: 20
    scaling:
      offset: none
    horizon_steps: 30
    f_max_hz: 1.0
    method: auto
    seed: 0
    min_samples: 60         # the first fit after the 6 s initial flight (10 Hz)
    stale_after_s: 3.0      # wall seconds: freezing the scaling over 60 fields takes ~0.3 s
    # The applied inputs (small messages) can trail the images (another DDS writer) by more than
    # the default 10 samples in a fast flight: a state then settles without its input (measured
    # once at real-time factor 7: 102 of 300).  50 pending fields hold 20 MB.
    pairing:
      max_pending: 50

# Flow past a rotating cylinder (the paper's Section V.A; input_design_ros/plants/cylinder.py):
# lbmpy lattice Boltzmann, 320x160 cells, Re = 100 on the radius (as the paper's WaterLily
# code), state = the vorticity field (n = 51,200), input = the rotation angle theta [rad].
# Time in convective units (radius / free stream); 10 samples per unit.
/**:
  ros__parameters:
    plant:
      kind: cylinder
      grid: 320x160
      reynolds: 100.0
      length: radius         # Re and time based on the radius (WaterLily's L); or diameter
      spinup: 200.0          # convective units from uniform flow to periodic shedding (cached)
      max_rate: 4.0          # the plant's own rate limit [rad per unit]: wall speed <= 4 U
      u_max: 25.132741228718345   # |theta| <= 8 pi, the initial forcing's amplitude
      cache_dir: runs/.cache # spin-up flows and compiled kernels
    initial_flight:
      seconds: 50.0          # convective units of theta(t) = 8 pi sin(0.125 t), as the paper
    horizon_steps: 500       # the paper plans the next 50 units
    u_min: [-25.132741228718345]
    u_max: [25.132741228718345]
    delta_max: [0.3141592653589793]  # rad per sample: the initial forcing's fastest turn (pi U)
    # the planners turn at most 0.05 rad per sample (wall speed U/2; the baselines keep delta_max):
    # the flow sees only the angle's rate, and plans at the full rate throughout left the reduced
    # model's sigma^2 6-27x the initial one (docs/experiments.md, the cylinder wake)
    validity_delta_max: [0.05]
    f_max_hz: 0.15           # multisine band top [1/unit]: past the wake's shedding, ~0.13 per unit
    method: sdp
    seed: 0

# The cylinder wake through the ROS graph (input-design demo --plant cylinder): the plant of
# config/cylinder.yaml (lbmpy, 320x160, Re = 100 on the radius, vorticity field n = 51,200 as a
# 32FC1 image), identified online by streaming DMDc (energy 0.9, as the paper) and excited by
# rotation plans replanned every 10 convective units in reduced coordinates.  Time: 1 s of sim
# time = 1 convective unit; 10 samples per unit.
/**:
  ros__parameters:
    plant:
      kind: cylinder
      grid: 320x160
      reynolds: 100.0
      length: radius
      spinup: 200.0          # cached under cache_dir after the first run
      max_rate: 4.0
      u_max: 25.132741228718345
      cache_dir: runs/.cache
    initial_flight:
      seconds: 30.0          # held random rotation (the bridge's initial flight)
      excitation: 0.5
    model: dmdc
    dmdc:
      energy: 0.9
      max_rank: 30
    scaling:
      offset: mean           # vorticity about the mean wake
    horizon_steps: 100       # 10 convective units per epoch
    u_min: [-25.132741228718345]
    u_max: [25.132741228718345]
    delta_max: [0.3141592653589793]
    f_max_hz: 0.15
    method: auto
    seed: 0
    min_samples: 300         # the first fit after the 30-unit initial flight
    stale_after_s: 5.0       # wall seconds: the first DMDc fit over 300 fields
    pairing:
      max_pending: 50

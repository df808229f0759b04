# Parameters of the ebrake estimator node:
#   ros2 run ebrake_estimator estimator_node --ros-args --params-file estimator.yaml -p use_sim_time:=true
# `/**` matches the node under any name. Ranges and units are in the parameter descriptors
# (docs/nodes.md lists them); these are the defaults. Every parameter is read at startup only.
/**:
  ros__parameters:
    kind: mlp                  # mlp | baseline | rls
    model_path: ""             # trained artifact; empty: the package's models/ artifact
    samples: 500               # MC-dropout passes S, 1
    window: 15                 # pairs n per window (must match the model), 1
    decimation: 10             # estimate every N plant steps (100 Hz at 1 kHz), <= window, 1
    seed: 0                    # seed of the dropout masks, 1
    degraded_threshold: 0.25   # normalized sigma above which the status is DEGRADED, 1
    stale_time: 0.05           # age of the newest valid pair beyond which the status is STALE, s
    aircraft_file: ""          # aircraft YAML of the reconstruction's load model; empty: P180
    rate_hz: 1000.0            # plant step rate (the simulator's rate_hz): step k is stamped k / rate_hz, Hz
    evidence:                  # tire evidence on lambda* (peak_low, peak_high, contradicted; docs/estimator.md)
      horizon: 0.24            # record of pairs fitted at each tick, s
      block: 0.02              # blocks the pairs are averaged over (the reconstruction's 2 tau), s
      significance: 3.0        # standard errors the friction slope must exceed to bound lambda*, 1
      min_spread: 0.002        # std of the block slips below which the fit says nothing, 1
      memory: 2.0              # how long a bound is kept, s
      jump: 0.02               # estimate change between ticks that forgets bounds and record, 1
      level_change: 0.2        # relative friction change that forgets a bound (another surface), 1
      margin: 0.05             # fraction of the estimate by which it must lie outside to be contradicted, 1
    limits:                    # plausible measurements; beyond them a value is rejected
      max_speed: 150.0         # m/s
      min_wheel_rate: -1.0     # rad/s (below zero only by sensor noise)
      max_wheel_rate: 1000.0   # rad/s
      min_torque: -200.0       # N m (below zero only by sensor noise)
      max_torque: 20000.0      # N m

# Parameters of the ebrake anti-skid controller (ROS 2 parameter file:
#   ros2 run ebrake_controller controller_node --ros-args --params-file controller.yaml).
# The in-process loop reads the same file (ebrake_controller.parameters.load_controller_config).
# Units and the reasoning behind each value: docs/controller.md.
/**:
  ros__parameters:
    # Set-point policy: mlp | oracle | fixed | uncertainty_aware | kalman | rls | probe (oracle: evaluation only).
    policy: mlp
    fixed_setpoint: 0.10          # 1, set point of the fixed policy
    fallback_setpoint: 0.06       # 1, used when the estimate is unusable (smallest reference lambda*, snow)
    conservative_setpoint: 0.12   # 1, lambda_c, floor of the uncertainty_aware set point (>= 97.9 % of mu* on dry, wet, snow)
    min_setpoint: 0.03            # 1, clip range of any set point
    max_setpoint: 0.30            # 1
    max_estimate_age: 0.05        # s, sim time since the estimate's stamp beyond which it is stale
    confidence_sigmas: 1.0        # 1, z: uncertainty_aware aims at max(lambda^ - z sigma, lambda_c)
    change_sigmas: 3.0            # 1, z_c: uncertainty_aware detects a drop lambda_prev - lambda > z_c sqrt(s_prev^2 + s^2)
    release_time: 0.0             # s, uncertainty_aware holds <= lambda_c this long after a detected drop (0: off)
    kalman_process_std: 0.0005    # 1, kalman: random-walk step sqrt(q) per estimate
    kalman_reset_sigmas: 3.0      # 1, kalman: restart at the estimate when |innovation| > g sqrt(S)
    probe:                        # the probe policy's dither of the set point (docs/controller.md, "Probe")
      amplitude: 0.06             # 1, +- this fraction of the base set point
      half_period: 0.08           # s, between two switches of the dither
      settle: 0.5                 # 1, fraction of each half left out of the fit (slip and actuator following)
      step: 0.06                  # 1, offset change per significant slope, fraction of the base set point
      max_offset: 0.1             # 1, bound of |offset|, in slip
      significance: 3.0           # 1, z a torque difference must exceed to move the offset
      jump: 0.02                  # 1, a base set-point change beyond this clears the offset (new surface)
    sliding_mode:
      reaching_gain: 20.0         # 1/s, k of s' = -k sat(s / phi)
      boundary_layer: 0.10        # 1, phi; k / phi = 200 1/s is the loop bandwidth
      integral_gain: 0.0          # 1/s, conditional integrator k_i (0: off)
    observer_time_constant: 0.002 # s, wheel-acceleration filter of the tire-torque observer
    min_speed: 3.0                # m/s, anti-skid cut-out speed (pilot demand passed through below)
    measurement_timeout: 0.02     # s, hold on missing data before release to the pilot
    lock_slip: 0.95               # 1, measured slip from which a wheel counts as locked
    pilot:
      torque: 8000.0              # N m per wheel, maximum-effort demand (the actuator's max torque)
      delay: 0.0                  # s after touchdown
      ramp_time: 0.2              # s from 0 to the full demand

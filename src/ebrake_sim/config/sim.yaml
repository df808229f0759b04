# Parameters of the ebrake_sim node: ros2 run ebrake_sim sim_node --ros-args --params-file sim.yaml
# `/**` matches the node under any name (the orchestrator renames it `sim`).
# Ranges and units are in the parameter descriptors (sim_node.PARAMETERS); these are the defaults.
/**:
  ros__parameters:
    scenario: Dry              # Table I name (Dry, Wet, Snow, SDS, ..., SD) or a scenario YAML path
    aircraft_file: ""          # aircraft/actuator/sensor YAML; empty: config/p180.yaml of the package
    actuator: ""               # brake actuator preset: slow, medium, fast; empty: the scenario's, else the aircraft file's
    seed: 0                    # sensor-noise seed, 1
    mode: lockstep             # lockstep | wall_clock
    rate_hz: 1000.0            # plant step rate, Hz
    lockstep_timeout: 0.5      # lockstep: wall-time bound of the wait for each command, s
    start_timeout: 30.0        # wall-time bound of the wait for controller and listeners before step 0, s
    min_subscribers: 1         # subscribers on /wheel_states to wait for before step 0, 1
    sensor_noise: true         # false: ideal sensors (truth runs)
    max_time: 120.0            # sim time after which an unfinished roll is aborted, s
    stop_speed: 5.0            # ground speed that ends the roll, m/s
    touchdown_speed: 0.0       # initial ground speed, m/s; 0: the aircraft file's

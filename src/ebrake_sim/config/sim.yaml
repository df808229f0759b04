# Parameters of the ebrake_sim node: ros2 run ebrake_sim sim_node --ros-args --params-file sim.yaml
# `/**` matches the node under any name (the orchestrator renames it `sim`).
# Ranges and units are in the parameter descriptors (sim_node.PARAMETERS, docs/nodes.md); these are the defaults.
# Every parameter is read at startup only. use_sim_time must stay false: the simulator is the clock.
/**:
  ros__parameters:
    scenario: Dry              # Table I name (Dry, Wet, Snow, SDS, ..., SD) or a scenario YAML path
    aircraft_file: ""          # aircraft/actuator/sensor YAML; empty: ebrake_common's config/p180.yaml
    actuator: ""               # brake actuator preset: slow, medium, fast; empty: the scenario's, else the aircraft file's
    seed: 0                    # sensor-noise seed, 1
    mode: lockstep             # lockstep | wall_clock
    rate_hz: 1000.0            # plant step rate, Hz
    lockstep_timeout: 0.0      # lockstep: 0 waits for each command (deterministic); > 0 (fault injection) holds after it, s
    stall_timeout: 20.0        # lockstep: wall time without the step's command after which the run fails (stalled), s
    start_timeout: 30.0        # wall-time bound of the wait for controller and listeners before step 0, s
    end_ack_timeout: 10.0      # end of the roll: wall-time bound of the wait until every reliable subscriber acknowledged it, s
    min_subscribers: 1         # subscribers on /wheel_states and /ground_speed to wait for before step 0, 1
    min_topic_subscribers: ""  # further topic=count pairs to wait for before step 0 (run_graph: /sim_status=2,/ground_truth=1)
    session: 0                 # sender id of the paired controller: only a /brake_command carrying it is applied, 1
    sensor_noise: true         # false: ideal sensors (truth runs)
    max_time: 120.0            # sim time after which an unfinished roll is aborted, s
    stop_speed: 5.0            # ground speed that ends the roll, m/s
    touchdown_speed: 0.0       # initial ground speed, m/s; 0: the aircraft file's

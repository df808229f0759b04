# Brake torque command for the two main wheels, from the slip controller.
uint8 MODE_REGULATING=0       # slip regulated to the set point
uint8 MODE_PILOT=1            # anti-skid inactive: pilot demand passed through (no estimate needed)
uint8 MODE_FALLBACK=2         # estimate stale/invalid: conservative set point in use
uint8 MODE_RELEASED=3         # wheel-rate or speed data lost: released to pilot demand

std_msgs/Header header        # stamp: sim time of the measurement this command answers
uint64 step                   # plant step index this command answers, 1
uint64 session                # sender id agreed at start-up with the simulator (its `session` parameter), 1
float64[2] torque             # commanded brake torque [left, right], N m, 0 <= torque <= pilot_demand
float64 pilot_demand          # pilot's brake torque demand per wheel, N m
float64[2] slip_setpoint      # slip set point in use [left, right], 1
uint8[2] mode                 # MODE_* per wheel [left, right]
string status                 # human-readable reason for the current mode

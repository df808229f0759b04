# Ground truth of the simulated landing roll, for evaluation only (no real sensor gives it).
std_msgs/Header header        # stamp: sim time
uint64 step                   # plant step index, 1
float64 position              # distance rolled since the start of braking, m
float64 speed                 # true ground speed, m/s
float64[2] angular_rate       # true wheel angular rate [left, right], rad/s
string[2] surface             # surface name under each wheel [left, right]
float64[2] optimal_slip       # true optimal slip lambda* of the surface under each wheel, 1
float64[2] peak_friction      # true peak friction mu* under each wheel, 1
float64[2] slip               # true slip [left, right], 1
float64[2] friction           # true friction coefficient [left, right], 1
float64[2] normal_load        # vertical load on each main wheel, N
float64[2] brake_torque       # true applied brake torque [left, right], N m

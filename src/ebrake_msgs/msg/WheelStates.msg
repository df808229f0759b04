# Measured state of the two braked main wheels.
uint8 LEFT=0
uint8 RIGHT=1

std_msgs/Header header          # stamp: sim time of the measurement
uint64 step                     # plant step index the measurement belongs to, 1
float64[2] angular_rate         # wheel angular rate [left, right], rad/s
float64[2] brake_torque         # applied (actuator output) brake torque [left, right], N m

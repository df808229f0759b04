# Measured longitudinal ground speed of the aircraft.
std_msgs/Header header  # stamp: sim time of the measurement
uint64 step             # plant step index the measurement belongs to, 1
float64 speed           # ground speed, m/s

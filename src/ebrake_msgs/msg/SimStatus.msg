# Progress and health of the simulator: published every 100 steps, and once more with FINISHED/ABORTED at the end.
uint8 STATE_RUNNING=0
uint8 STATE_FINISHED=1        # roll ended at the stop-speed threshold
uint8 STATE_ABORTED=2         # roll ended for another reason (time limit, error)

std_msgs/Header header        # stamp: sim time
uint64 step                   # plant step index, 1
uint8 state                   # STATE_*
float64 position              # distance rolled, m
float64 elapsed               # sim time since the start of braking, s
float64 stopping_distance     # distance at which the speed crossed the stop speed (interpolated), m; NaN while running
float64 stopping_time         # time at which the speed crossed the stop speed (interpolated), s; NaN while running
uint64 missed_steps           # lockstep steps held at the last command (command not in time), 1
uint64 rejected_commands      # commands rejected as invalid (NaN, inf, negative), 1
uint64 deadline_misses        # wall-clock mode: steps that overran their period, 1
string reason                 # why the roll ended, empty while running
# What the simulator published over the roll, one entry per topic: filled in the final status only (empty while running).
string[] topics               # the simulator's topics as remapped (/clock, /ground_speed, /wheel_states, /ground_truth, /sim_status)
uint64[] published            # messages published on each of topics over the whole roll (on /sim_status: this one included), 1
uint64[] every                # steps between two messages on each of topics: steps 0, every, 2 every, ... below the last, and the last, 1

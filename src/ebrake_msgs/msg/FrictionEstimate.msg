# Online estimate of the optimal slip of one wheel, with its MC-dropout uncertainty.
uint8 LEFT=0
uint8 RIGHT=1

uint8 STATUS_WARMING_UP=0     # window not yet full: estimate not usable
uint8 STATUS_OK=1             # estimate valid
uint8 STATUS_DEGRADED=2       # estimate valid but untrustworthy (normalized sigma above threshold)
uint8 STATUS_STALE=3          # no valid (slip, friction) pair for too long
uint8 STATUS_INVALID=4        # inputs or model output rejected

std_msgs/Header header        # stamp: sim time of the newest pair in the window
uint64 step                   # estimator tick: plant step k of the newest measurement taken, 1
uint8 wheel                   # LEFT or RIGHT
float64 optimal_slip          # MC-dropout mean of the optimal slip lambda*, 1
float64 sigma                 # predictive standard deviation of lambda*, 1
float64 normalized_sigma      # sigma / optimal_slip, 1
float64 slip                  # latest reconstructed slip lambda, 1
float64 friction              # latest reconstructed friction coefficient mu, 1
uint32 window_fill            # number of valid pairs in the window, 1
uint32 window_size            # window length n, 1
uint32 samples                # Monte Carlo dropout passes S used, 1
uint32 rejected               # pairs rejected since start (NaN, inf, low speed, ...), 1
uint8 status                  # STATUS_*
float64 ood_score  # out-of-distribution measure, 1; >= 1 means flagged
bool out_of_distribution  # ood_score >= 1
float64 peak_low 0.0  # tire evidence: lambda* > peak_low, 1 (0 when the tire has not said)
float64 peak_high 1.0  # tire evidence: lambda* < peak_high, 1 (1 when the tire has not said)
bool contradicted  # optimal_slip outside (peak_low, peak_high): the tire says the peak is elsewhere

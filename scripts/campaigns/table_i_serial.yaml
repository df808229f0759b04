# The serial campaign of scripts/campaign.py --seeds 0 1 2 --fixed 0.10 (15 Table I scenarios x mlp,
# oracle, fixed at 0.10, uncertainty_aware x seeds 0, 1, 2 = 180 landings), for the check that the Dask
# engine gives the same figures to the last digit: python scripts/bench_campaign.py serial-check.
name: table_i_serial
scenarios: [table_i]
policies: [mlp, oracle, {fixed: [0.10]}, uncertainty_aware]
seeds: [0, 1, 2]

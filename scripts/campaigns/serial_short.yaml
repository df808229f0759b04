# Four short Table I runways of the serial campaign, for the equality check on a loaded machine:
#   python scripts/campaign.py --scenarios Dry Wet DW WD --seeds 0 1 2 --fixed 0.10 --out out/serial_short
#   python scripts/campaign_dask.py scripts/campaigns/serial_short.yaml
#   python scripts/bench_campaign.py serial-check out/serial_short/results.json out/campaigns/serial_short
name: serial_short
scenarios: [Dry, Wet, DW, WD]
policies: [mlp, oracle, {fixed: [0.10]}, uncertainty_aware]
seeds: [0, 1, 2]

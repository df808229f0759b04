# 1,000 landings, the end-to-end run of docs/campaign.md: 10 runways (Table I transitions, split-mu, an
# off-family one) x 25 drawn aircraft / actuator / sensor sets x 4 policies x 1 seed.
#   python scripts/campaign_dask.py scripts/campaigns/thousand.yaml
name: thousand
description: 10 runways x 25 drawn mass, touchdown speed, actuator preset and sensor noise x 4 policies
scenarios: [Dry, Wet, DW, WD, DSW, WDW, DWD, SD, split_mu_dry_wet, OffTable]
policies: [mlp, oracle, uncertainty_aware, {fixed: [0.12]}]
seeds: [0]
draws:
  count: 25
  seed: 1000
  parameters:
    mass: {uniform: [3800.0, 4965.0]}
    touchdown_speed: {uniform: [40.0, 55.0]}
    actuator: {choice: [slow, medium, fast]}
    sensor_noise_scale: {choice: [0.5, 1.0, 2.0]}

# A small campaign for the tests and a first try (a few short landings):
#   python scripts/campaign_dask.py scripts/campaigns/tiny.yaml --workers 2
name: tiny
description: dry and wet runways, two policies, two seeds, two drawn aircraft masses
scenarios: [Dry, Wet]
policies: [oracle, {fixed: [0.12]}]
seeds: [0, 1]
constants:
  landing.touchdown_speed: 30.0
draws:
  count: 2
  seed: 5
  parameters:
    mass: {uniform: [4200.0, 4965.0]}

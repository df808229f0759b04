# 10,000 landings: the 15 Table I runways and the split-mu one x 25 drawn aircraft / actuator / sensor sets x 5 policies x 5 seeds.
#   python scripts/campaign_dask.py scripts/campaigns/fleet_10k.yaml
# The draws span the fleet's landing masses (P180: 4,965 kg maximum landing weight), touchdown speeds
# around V_REF, the brake actuator presets (ebrake_sim.actuator_presets) and sensor noise from half to
# twice the shipped standard deviations (docs/campaign.md).
name: fleet_10k
description: Table I and split-mu runways x drawn mass, touchdown speed, actuator preset and sensor noise x policies x seeds
scenarios: [table_i, split_mu_dry_wet]
policies: [mlp, oracle, uncertainty_aware, {fixed: [0.08, 0.12]}]
seeds: {start: 0, count: 5}
draws:
  count: 25
  seed: 2026
  parameters:
    mass: {uniform: [3800.0, 4965.0]}
    touchdown_speed: {uniform: [40.0, 55.0]}
    actuator: {choice: [slow, medium, fast]}
    sensor_noise_scale: {choice: [0.5, 1.0, 2.0]}

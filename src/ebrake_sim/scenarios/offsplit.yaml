# Off the estimator's training family, split-mu: a table road under one wheel and an unseen law
# under the other, then a user-defined magic-formula surface under both (a template for your own:
# any law of ebrake_sim.runway.LAWS with its parameters; unphysical values are refused).
# The plant models the longitudinal roll only: the yaw moment of unequal braking is not simulated.
name: OffSplit
description: left cobblestone wet, right magic formula dry; both on a custom magic-formula surface after 70 m
surfaces:
  worn_grooved: {law: pacejka, stiffness: 8.0, shape: 1.6, peak: 0.7, curvature: 0.5}
segments:
  - {start: 0.0, left: cobblestone_wet, right: mf_dry}
  - {start: 70.0, surface: worn_grooved}

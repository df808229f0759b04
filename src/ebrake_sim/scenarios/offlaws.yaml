# Off the estimator's training family: friction laws it never saw. Pacejka's magic formula with
# the typical dry and wet tarmac coefficients (MathWorks Simscape, after Pacejka) and a Kiencke
# rational curve (ebrake_sim.kiencke).
name: OffLaws
description: Magic formula dry -> Kiencke wet -> Magic formula wet
segments:
  - {start: 0.0, surface: mf_dry}
  - {start: 45.0, surface: kiencke_wet}
  - {start: 90.0, surface: mf_wet}

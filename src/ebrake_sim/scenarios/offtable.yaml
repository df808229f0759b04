# Off the estimator's training family: roads of the standard Burckhardt table (Kiencke & Nielsen)
# that the paper's dry/wet/snow path does not pass through, with a short ice patch.
# Ice (c3 = 0) has no interior friction peak: its lambda* is taken as 1, the end of the slip range.
name: OffTable
description: Concrete dry -> Cobblestone wet -> Ice patch -> Concrete dry
segments:
  - {start: 0.0, surface: concrete_dry}
  - {start: 40.0, surface: cobblestone_wet}
  - {start: 80.0, surface: ice}
  - {start: 95.0, surface: concrete_dry}

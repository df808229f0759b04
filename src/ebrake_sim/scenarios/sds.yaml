# Table I of Crocetti et al. 2021: multi-transition scenario SDS.
# Transitions at 45, 90 m: below 1/3 and 2/3 of the shortest roll any brake law can achieve
# with the default aircraft (138 m from 50 to 5 m/s at the dry peak friction), so every segment is reached.
name: SDS
description: Snow -> Dry -> Snow
segments:
  - {start: 0.0, surface: snow}
  - {start: 45.0, surface: dry}
  - {start: 90.0, surface: snow}

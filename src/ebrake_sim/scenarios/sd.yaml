# Table I of Crocetti et al. 2021: multi-transition scenario SD.
# Transitions at 65 m: below 1/2 of the shortest roll any brake law can achieve
# with the default aircraft (138 m from 50 to 5 m/s at the dry peak friction), so every segment is reached.
name: SD
description: Snow -> Dry
segments:
  - {start: 0.0, surface: snow}
  - {start: 65.0, surface: dry}

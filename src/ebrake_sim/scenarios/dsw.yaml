# Table I of Crocetti et al. 2021: multi-transition scenario DSW.
# Transitions at 45, 90 m: below 1/3 and 2/3 of the shortest roll any brake law can achieve
# with the default aircraft (138 m from 50 to 5 m/s at the dry peak friction), so every segment is reached.
name: DSW
description: Dry -> Snow -> Wet
segments:
  - {start: 0.0, surface: dry}
  - {start: 45.0, surface: snow}
  - {start: 90.0, surface: wet}

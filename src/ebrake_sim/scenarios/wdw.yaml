# Table I of Crocetti et al. 2021: multi-transition scenario WDW.
# Transitions at 45, 90 m: below 1/3 and 2/3 of the shortest roll any brake law can achieve
# with the default aircraft (138 m from 50 to 5 m/s at the dry peak friction), so every segment is reached.
name: WDW
description: Wet -> Dry -> Wet
segments:
  - {start: 0.0, surface: wet}
  - {start: 45.0, surface: dry}
  - {start: 90.0, surface: wet}

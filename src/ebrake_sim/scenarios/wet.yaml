# Table I of Crocetti et al. 2021: fixed scenario Wet.
name: Wet
description: Wet
segments:
  - {start: 0.0, surface: wet}

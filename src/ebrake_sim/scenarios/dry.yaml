# Table I of Crocetti et al. 2021: fixed scenario Dry.
name: Dry
description: Dry
segments:
  - {start: 0.0, surface: dry}

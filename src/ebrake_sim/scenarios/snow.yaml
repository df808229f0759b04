# Table I of Crocetti et al. 2021: fixed scenario Snow.
name: Snow
description: Snow
segments:
  - {start: 0.0, surface: snow}

# Example of a user scenario: split-mu (a different surface under each main wheel), then both on dry.
# The plant models the longitudinal roll only: the yaw moment of unequal braking is not simulated.
name: split_mu_dry_wet
description: left wheel on dry, right wheel on wet, both on dry after 90 m
segments:
  - {start: 0.0, left: dry, right: wet}
  - {start: 90.0, surface: dry}

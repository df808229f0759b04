# Piaggio P180 Avanti-class aircraft for the landing-roll plant of eqs. (1)-(4).
# Every value: its unit, and its provenance: `public` (ref: where it is published) or
# `assumption` (ref: the reasoning). A user file may also give plain numbers.
# The aerodynamic coefficients are K = 1/2 rho S C with rho = 1.225 kg/m^3 (ISA sea level)
# and S = 16.0 m^2 (P180 wing area, public); the ground-roll C_D and C_L are assumptions.
name: p180

aircraft:
  mass:
    value: 4965.0
    unit: kg
    source: public
    ref: "P.180 Avanti II/EVO maximum landing weight 10,945 lb = 4,965 kg (manufacturer specification; EASA type-certificate data sheet of the P.180)"
  wheel_radius:
    value: 0.25
    unit: m
    source: assumption
    ref: "rolling radius of a main tire of about 0.5 m diameter (issue 3: about 0.25 m); not taken from a tire data sheet"
  wheel_inertia:
    value: 0.45
    unit: kg m^2
    source: assumption
    ref: "tire about 10 kg as a ring at ~0.2 m (0.32) + wheel hub 5 kg at ~0.1 m (0.05) + brake rotors ~4 kg at ~0.12 m (0.06); same J as the authors' public simulation (DNN-KF-Slip)"
  drag_coefficient:
    value: 0.98
    unit: N s^2/m^2
    source: assumption
    ref: "1/2 rho S C_D with C_D = 0.10 in landing configuration on the ground (flaps and gear down); rho, S public"
  lift_coefficient:
    value: 5.88
    unit: N s^2/m^2
    source: assumption
    ref: "1/2 rho S C_L with C_L = 0.6 in ground-roll attitude with flaps down (the P180 has no lift dumpers): lift is 30 % of the weight at 50 m/s; rho, S public"
  load_share:
    value: 0.45
    unit: "1"
    source: public
    ref: "Q_g = 0.45 per main wheel, Crocetti et al. 2021, section II-A, eq. (3)"
  gravity:
    value: 9.80665
    unit: m/s^2
    source: public
    ref: "standard gravity (CGPM 1901)"
  touchdown_speed:
    value: 50.0
    unit: m/s
    source: assumption
    ref: "about 97 kt, near V_REF of the P180 at landing mass (issue 3: about 50 m/s)"

actuator:
  time_constant:
    value: 0.02
    unit: s
    source: assumption
    ref: "electromechanical brake torque loop of about 8 Hz bandwidth (first-order lag)"
  rate_limit:
    value: 40000.0
    unit: N m/s
    source: assumption
    ref: "ball-screw motor speed limit: 0 to max_torque in 0.2 s"
  max_torque:
    value: 8000.0
    unit: N m
    source: assumption
    ref: "about 25 % above the dry-asphalt peak friction torque r mu* Q_g M g = 6.3 kN m, so that on every reference surface the anti-skid, not the brake, limits braking (the paper's experiments drive dry asphalt past lambda*)"

sensors:
  speed_noise:
    value: 0.02
    unit: m/s
    source: assumption
    ref: "1-sigma white noise of an inertial/GNSS ground-speed source at the plant rate"
  wheel_rate_noise:
    value: 0.05
    unit: rad/s
    source: assumption
    ref: "1-sigma white noise of a wheel-speed transducer (0.01 m/s at r = 0.25 m)"
  torque_noise:
    value: 10.0
    unit: N m
    source: assumption
    ref: "1-sigma white noise of the actuator torque estimate (about 0.1 % of max_torque)"
  encoder_counts:
    value: 0
    unit: counts/rev
    source: assumption
    ref: "no encoder quantization by default; e.g. 4096 models an incremental encoder read once per step"

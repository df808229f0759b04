"""Aircraft landing-roll plant: dynamics, Burckhardt friction, runway surfaces, actuators, sensors."""

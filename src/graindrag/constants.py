"""Physical constants every module takes from here (SI)."""

# gravity of the scenarios (the thesis's 9.81 m/s^2; a Simulation takes any vector)
STANDARD_GRAVITY_M_PER_S2 = 9.81

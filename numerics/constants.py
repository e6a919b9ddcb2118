"""Physical constants, one definition each."""

GRAVITY = 9.81  # m/s^2, standard gravity as the paper uses it (mu g)

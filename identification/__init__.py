"""Identification of the planners' acceleration envelope from the simulated car.

Holds: ``sampling`` (random sampling of the plant's accelerations), ``fit`` (the paper's
envelope shapes fitted inside the sampled sets) and ``braking`` (two polygon rows that keep
braking while turning inside the car's g-g-v diagram, :mod:`limit`).

May import: limit, sim, nearlimit, numerics.
"""

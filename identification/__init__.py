"""Identification of the planners' acceleration envelope from the simulated car.

Holds: ``sampling`` (random sampling of the plant's accelerations) and ``fit`` (the paper's
envelope shapes fitted inside the sampled sets).

May import: sim, nearlimit, numerics.
"""

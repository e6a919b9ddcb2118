"""The car's true limit: the g-g-v diagram of the plant and the minimum lap time on it.

Holds: ``steady_state`` (the plant's quasi-steady states and the largest acceleration along a
direction, CasADi + IPOPT on :func:`sim.plant.dynamics`), ``ggv`` (the g-g-v diagram over
speed: computed, saved, shipped in ``data/``, queried) and ``lap`` (the limit lap: the QSS
passes of :mod:`nearlimit.qss` on the g-g-v, cached per scenario content).

May import: sim, nearlimit, numerics.
"""

"""The closed loop: the plant, a low-level controller and a planner driven together.

Holds: ``runner`` (:func:`run_closed_loop`: plant at 1 ms, controller at 100 Hz, replanning
every 100 ms with the simulation paused), ``summary`` (the run summary of docs/design.md)
and ``car`` (the planners' view of the simulated car).

May import: sim, controllers, nearlimit, numerics.
"""

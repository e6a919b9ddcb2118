"""The simulated world: the Magic Formula tire, the vehicle, the 9-DoF plant.

Holds: ``tire`` (pure and combined slip, Pacejka 2006), ``tire_params`` (the coefficient set and
its TNO ``.tir`` parser; ``data/`` ships the book's tire), ``vehicle`` (the car's parameters and
drivetrain), ``plant`` (the 9-DoF dynamics, paper eqs. (1)-(6), integrated by RK4 and compiled).
It stands in for the paper's PreScan: it knows nothing of plans, planners or controllers.

May import: numerics.
"""

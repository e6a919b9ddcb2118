"""The simulated world: Magic Formula tire, vehicle parameters, the 9-DoF plant."""

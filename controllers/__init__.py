"""Low-level controllers: they turn a plan into the plant's wheel torques and steering.

Holds: ``speed_loop`` (the speed loop with its friction-circle cap, and the steering-law base
class), ``stanley`` (the default geometric tracking controller), ``paper_pid`` (the paper's
look-ahead lateral PID), ``by_name`` (the controllers by name, and the one default).

May import: sim, nearlimit, numerics.
"""

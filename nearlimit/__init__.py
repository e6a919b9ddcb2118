"""nearlimit: trajectory planning near the limits of tire grip (Altche et al. 2017)."""

__version__ = "0.1.0"

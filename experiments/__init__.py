"""Scenarios, the paper's experiments, benchmarks and the ``nearlimit`` command line."""

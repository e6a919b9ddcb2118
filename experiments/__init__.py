"""Scenarios, comparisons, the paper's experiments, benchmarks and the ``nearlimit`` command line.

Holds: ``scenario`` (scenario files, built-ins in ``scenarios/``), ``planners`` (planners by
name), ``setup`` (the closed loop's switches), ``comparison`` (running planners on a
scenario), ``tables`` (the printed tables), ``ablation``, ``bench``, ``reference_fits`` (the
reference-fit table), ``plots``, ``envelope_figures``, ``random_scenario`` (random scenario
files), ``random_eval`` (planners on many random scenarios), ``sweep_file``, ``sweep_worker``,
``sweep`` and ``sweep_report`` (sweeps on Dask distributed) and ``cli``.

May import: everything.
"""

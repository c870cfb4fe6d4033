"""The planner benchmark behind ``ctroad bench``: scenes × |Q| × seeds × planners.

:mod:`ctroad.bench.grid` runs the pass tests (a process pool) and aggregates them
per cell the way the paper's Table 1 does; :mod:`ctroad.bench.report` writes the
Markdown table, the CSVs and the PNG plots, with the paper's figures beside ours;
:mod:`ctroad.bench.host_speed` times a fixed workload, to read latencies beside the
host's own speed.
"""

"""Closed-loop evaluation: the paper's experiments (docs/architecture.md, Evaluation) run in lock-step
on the simulator through the very same service logic modules, in-process or over Zenoh.

methods.py   which controller / weights / BEV refinement each compared method uses
stack.py     builds the four services' logic for one method and episode
episode.py   runs one episode, returns its result (and optionally its trajectory)
experiments.py  the paper's experiments as lists of jobs
bench.py     runs jobs on worker processes, JSONL results, resume
report.py    tables.md and plots
demo.py      the main job: a real-time distributed Opposite-180 episode
"""

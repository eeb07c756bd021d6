"""The run layer: one :class:`~taichi_sph.run.simulation.Simulation` steps a scene's setup.

``simulation`` (the loop: steps, output schedule, checks, signals, checkpoints taken and restored),
beside it ``folder`` (the output folder's policy), ``log`` (log.txt), ``provenance`` (versions,
git, machine for run.json) and ``summary`` (conservation measures).
"""

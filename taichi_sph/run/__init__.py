"""The run layer: one :class:`~taichi_sph.run.simulation.Simulation` steps a scene's setup.

``simulation`` (the loop: steps, the output schedule, NaN and time-step checks, checkpoints taken
and restored), beside it one module per job: ``folder`` (the output folder's policy, clearing an
earlier run), ``log`` (log.txt), ``provenance`` (versions, git, machine; run.json), ``signals``
(stopping at a step boundary on SIGINT/SIGTERM), ``failure`` (failure.json) and ``summary``
(summary.json and its conservation measures). Checkpoint files themselves are
:mod:`taichi_sph.io.checkpoint`'s.
"""

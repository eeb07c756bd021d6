"""The self-gravity solver interface: what :class:`~taichi_sph.system.System` asks of a solver.

A solver is built as ``Solver(G, softening=..., dim=..., precision=..., capacity=...)`` (G in the
run's internal units; ``softening`` a name of :mod:`.softening`; ``precision`` its pair
arithmetic) and provides

* ``accumulate(x, m, h, acc, pot=None, n=None, targets=None, n_targets=None)``: ADD the
  acceleration of particles 0..n-1 on the targets (all, or the ``n_targets`` indices in the i32
  field ``targets``: the active particles of individual time steps) to ``acc``, and WRITE each
  target's specific potential (no self term) to ``pot`` unless it is None;
* ``potential_energy(m, pot, n)``: E_pot = 1/2 sum m_i pot_i;
* ``name``: the softening's name, for the summary.

Adding a solver (a tree, a particle mesh) is one file with a subclass and one line in
``taichi_sph.gravity.REGISTRY``; ``Physics.gravity_solver`` picks it.
"""


class GravitySolver:
    name = "gravity"

    def accumulate(self, x, m, h, acc, pot=None, n=None, targets=None, n_targets=None) -> None:  # pragma: no cover
        raise NotImplementedError

    def potential_energy(self, m, pot, n: int) -> float:  # pragma: no cover - interface
        raise NotImplementedError

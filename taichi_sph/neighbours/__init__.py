"""Neighbour search: a spatial hash (:class:`HashGrid`), its multi-level use sized from the smoothing lengths
(:class:`NeighbourSearch`), and the per-particle lists built from it (:class:`NeighbourList`)."""
from .hash_grid import HashGrid, NeighbourSearch
from .pair_list import NeighbourList

__all__ = ["HashGrid", "NeighbourList", "NeighbourSearch"]

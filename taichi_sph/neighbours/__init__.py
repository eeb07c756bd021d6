"""Neighbour search: a spatial hash (:class:`HashGrid`) and its multi-level use sized from the smoothing lengths (:class:`NeighbourSearch`)."""
from .hash_grid import HashGrid, NeighbourSearch

__all__ = ["HashGrid", "NeighbourSearch"]

"""The drilling task: a hole along an axis through a bone plate, with the thrust dropping at breakthrough
(:mod:`~vgt7sim.tasks.drilling.task`), its metrics (:mod:`~vgt7sim.tasks.drilling.metrics`), its figure and its
TOML file (:mod:`~vgt7sim.tasks.drilling.file`)."""

from vgt7sim.tasks.drilling.metrics import PLUNGE_WINDOW, drilling_metrics
from vgt7sim.tasks.drilling.task import DEFAULT_LAYERS, DrillingForces, DrillingTask, Layer

__all__ = ["DEFAULT_LAYERS", "PLUNGE_WINDOW", "DrillingForces", "DrillingTask", "Layer", "drilling_metrics"]

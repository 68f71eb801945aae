"""Analyses of a run before it runs: the linear stability of its sampled loop (:mod:`.stability`)."""

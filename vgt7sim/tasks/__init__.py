"""What a run is asked to do: the :class:`~vgt7sim.tasks.base.Task` interface and its implementations (the
paper's case studies, a path file under a case, drilling), their force models on the plant, and the registry that
finds a task by name, file or class. Nothing outside this package names a task."""

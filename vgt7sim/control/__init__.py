"""Controllers (one module each), their common interface and the genetic algorithm. Never imports MuJoCo:
a controller sees only measurements and its own model.
"""

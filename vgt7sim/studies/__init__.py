"""Studies over many runs: the main job (the paper's case studies and table), and model-mismatch studies
(factors, study specs, the trial runner, reports).
"""

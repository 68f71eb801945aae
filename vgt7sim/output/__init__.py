"""Results on disk: atomic writes, the run-directory format (the only code that knows its files), figures
and offscreen renders.
"""

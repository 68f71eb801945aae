"""What a run is asked to do: the case studies (paths, gains, thresholds) and the external-force models."""

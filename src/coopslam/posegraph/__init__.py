"""Smoothing a filter's trajectory with a pose graph (:mod:`.graph`: the least squares; :mod:`.smoother`:
the constraints from scan matching against submaps)."""

"""Benchmarks of rescue_vslam (``./rescue bench`` runs ``python -m bench.run``)."""

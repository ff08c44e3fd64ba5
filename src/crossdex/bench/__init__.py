"""Benchmarks of the project's hot paths (``crossdex bench``; ``make bench``)."""

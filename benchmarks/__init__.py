"""Benchmark commands behind ``parkour bench``; each prints and writes its figures."""

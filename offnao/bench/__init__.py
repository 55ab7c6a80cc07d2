"""Performance benchmarks: ``offnao bench`` (suite.py) and its micro-benchmarks."""

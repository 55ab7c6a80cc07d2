"""offnao benchmarks: `make bench` (python -m bench). Speed and memory targets live here,
never in unit tests."""

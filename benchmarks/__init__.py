"""pamjax benchmarks: `python -m benchmarks` (see benchmarks/README.md); not part of the tests."""

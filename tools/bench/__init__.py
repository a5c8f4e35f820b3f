"""`torobo bench NAME`: benchmarks that write JSON. One module per benchmark in this package,
listed in `BENCHMARKS` of `tools/cli/bench.py`; each has `add_arguments(parser)` and
`run(args) -> dict` (the result, written as JSON by the command)."""

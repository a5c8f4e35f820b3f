"""`torobo bench NAME`: benchmarks that write JSON. One module per benchmark in this package,
named in `BENCHMARKS` of `registry.py`, which declares what each provides (`Benchmark`:
`add_arguments(parser)` and `run(args) -> dict`, the result written as JSON by the command);
`timing.py` holds the measuring helpers they share."""

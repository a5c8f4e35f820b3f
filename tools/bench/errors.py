"""Errors of the benchmarks: a measurement that could not be made as asked."""

from torobo.errors import ToroboError


class BenchmarkError(ToroboError):
    """A benchmark that could not measure: the robot faulted, a case did not complete."""

"""What the user runs: the `torobo` command line (`cli/`), the paper's interaction experiments
as a library (`interaction/`) and the benchmarks (`bench/`)."""

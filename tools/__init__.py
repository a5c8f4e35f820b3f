"""What the user runs: the `torobo` command line (`cli/`), the paper's interaction experiments
as a library (`interaction/`) and the benchmarks (`bench/`)."""

from torobo.import_root import require_name

require_name(__name__, "torobo.tools")

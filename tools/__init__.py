"""What the user runs: the `torobo` command line (`cli/`), the paper's interaction sessions as
a library (`interaction/`), grids of sessions and trainings with the paper's experiments among
them (`sweep/`), views of run folders (`view/`) and the benchmarks (`bench/`)."""

from torobo.import_root import require_name

require_name(__name__, "torobo.tools")

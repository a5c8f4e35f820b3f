"""The `torobo` command line: one module per subcommand, each with `register(subparsers)`.
They parse arguments, call the library and print; what they run lives in the packages."""

from torobo.tools.cli.main import main

__all__ = ["main"]

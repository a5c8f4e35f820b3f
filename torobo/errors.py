"""The one root of the errors torobo raises on purpose.

Every package derives its typed errors from `ToroboError` (`torobo.hal.errors`,
`torobo.estimators.errors`, ...), so the command line prints any of them as one line and exits
2, and anything else is a bug that shows its traceback. This module imports nothing, so
`torobo.pvrnn` uses it without loading robot code.
"""


class ToroboError(Exception):
    """A setting, file or call the user can fix; the message says what is wrong and what to
    do."""

"""The one import root, kept: a package folder imported by its folder's name (`import pvrnn`
from the project's root, where the folder is on the path) would load a second copy of the
package, whose classes and errors are not those of `torobo.pvrnn`."""


def require_name(name: str, home: str) -> None:
    """Refuse the face `name` of the package installed as `home` unless it is loaded as `home`.

    Called by each top-level folder's `__init__` with its own `__name__`."""
    if name != home:
        raise ImportError(
            f"{name!r} is the folder of the package {home!r}: import {home} instead "
            f"(as {name!r} it would be a second copy, whose classes and errors are not torobo's)",
            name=name,
        )

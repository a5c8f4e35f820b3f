"""The reference of the robot YAML, generated from the schema so it cannot drift."""

from __future__ import annotations

import types
import typing
from typing import Any

from pydantic import BaseModel

from torobo.hal.config import RobotConfig

HEADER = """# Robot YAML reference

Generated from `torobo_hal/config.py` by `torobo check --schema`; do not edit by hand.
Every key with its type, default and unit. Unknown keys are errors. Joint order everywhere
in the stack is the order of the `joints` mapping.

| key | type | default | meaning [unit] |
| --- | --- | --- | --- |
"""


def schema_markdown() -> str:
    rows: list[str] = []
    _walk(RobotConfig, "", rows)
    return HEADER + "\n".join(rows) + "\n"


def _walk(model: type[BaseModel], prefix: str, rows: list[str]) -> None:
    for name, field in model.model_fields.items():
        if field.exclude:
            continue
        key = f"{prefix}{name}"
        ann = field.annotation
        section = _section_model(ann)
        if section is not None:
            rows.append(f"| `{key}` | section | | {field.description} |")
            _walk(section, f"{key}.", rows)
            continue
        if _list_item_model(ann) is not None:
            rows.append(f"| `{key}` | list of sections | | {field.description} |")
            _walk(_list_item_model(ann), f"{key}[].", rows)
            continue
        if typing.get_origin(ann) is dict and _section_model(typing.get_args(ann)[1]):
            rows.append(f"| `{key}` | mapping name: section | | {field.description} |")
            _walk(_section_model(typing.get_args(ann)[1]), f"{key}.<name>.", rows)
            continue
        rows.append(f"| `{key}` | {_type_name(ann)} | {_default(field)} | {field.description} |")


def _section_model(ann: Any) -> type[BaseModel] | None:
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    if isinstance(ann, types.UnionType) or typing.get_origin(ann) is typing.Union:
        models = [a for a in typing.get_args(ann) if a is not type(None)]
        if len(models) == 1:
            return _section_model(models[0])
    return None


def _list_item_model(ann: Any) -> type[BaseModel] | None:
    """The section of a `list[Section]` field (possibly Annotated), else None."""
    if typing.get_origin(ann) is typing.Annotated:
        ann = typing.get_args(ann)[0]
    if typing.get_origin(ann) is list:
        return _section_model(typing.get_args(ann)[0])
    return None


def _type_name(ann: Any) -> str:
    origin, args = typing.get_origin(ann), typing.get_args(ann)
    if origin is typing.Annotated:
        return _type_name(args[0])
    if origin is typing.Literal:
        return "one of " + ", ".join(f"`{a}`" for a in args)
    if origin is list:
        return f"list of {_type_name(args[0])}"
    if origin is dict:
        return f"mapping {_type_name(args[0])}: {_type_name(args[1])}"
    if isinstance(ann, types.UnionType) or origin is typing.Union:
        return " or ".join(_type_name(a) for a in args if a is not type(None))
    return getattr(ann, "__name__", str(ann))


def _default(field: Any) -> str:
    if field.is_required():
        return "required"
    if field.default_factory is not None:
        return "see section"
    return f"`{field.default}`"

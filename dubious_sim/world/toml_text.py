"""Writing a scenario document as TOML text (the format of docs/formats.md section 1).

A small writer for the shapes a scenario holds: top-level scalars, tables of scalars and lists,
arrays of tables, numbers, strings, booleans and nested lists of numbers. `tomllib` reads what
it writes back to the same values (tests/test_toml_text.py).
"""

from __future__ import annotations

import json
import math
from typing import Any


def dumps(document: dict[str, Any]) -> str:
    """TOML text of a scenario document.

    Args:
        document: a dict whose values are scalars, lists of scalars or lists, tables (dicts of
            those) or lists of tables; key order is kept.

    Returns:
        The text, ending with a newline.
    """
    lines: list[str] = []
    tables = []
    for key, value in document.items():
        if isinstance(value, dict):
            tables.append((key, value, False))
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            tables.append((key, value, True))
        else:
            lines.append(f"{_key(key)} = {_value(value)}")
    for key, value, many in tables:
        for item in (value if many else [value]):
            lines.append("")
            lines.append(f"[[{_key(key)}]]" if many else f"[{_key(key)}]")
            for k, v in item.items():
                lines.append(f"{_key(k)} = {_value(v)}")
    return "\n".join(lines).lstrip("\n") + "\n"


def _key(key: str) -> str:
    if key and all(c.isascii() and (c.isalnum() or c in "_-") for c in key):
        return key
    return _string(key)


def _string(text: str) -> str:
    # JSON's escapes are TOML's basic-string escapes; DEL must be escaped in TOML too.
    return json.dumps(text, ensure_ascii=False).replace("\x7f", "\\u007f")


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"{value!r}: a scenario holds finite numbers only")
        text = repr(value)
        return text if any(c in text for c in ".en") else text + ".0"
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")

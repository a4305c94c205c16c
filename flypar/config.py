"""TOML files of the package's frozen dataclasses (robot parameters, gains).

One set of helpers for every settings type that a user writes by hand: read a
file (a :class:`~flypar.errors.ParameterError` names the file or the key),
refuse unknown keys with the nearest known one ("did you mean"), and write a
complete, commented template whose comments are the fields' own docstrings.
"""

from __future__ import annotations

import ast
import dataclasses
import difflib
import functools
import inspect
import sys
import textwrap
from pathlib import Path
from typing import TypeVar

from .errors import ParameterError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib


def read_toml(path: str | Path) -> dict:
    """The mapping in the TOML file ``path``.

    Raises
    ------
    ParameterError
        ``field == "file"``: the file is missing, unreadable or not valid TOML.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ParameterError("file", str(path), f"cannot be read ({exc.strerror})") from exc
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError("file", str(path), f"is not valid TOML: {exc}") from exc


def check_keys(cls: type, values: dict) -> None:
    """Refuse a key of ``values`` that is not a field of the dataclass ``cls``.

    The message suggests the closest field name, as in ``link_lenght`` → ``link_length``.
    """
    known = [f.name for f in dataclasses.fields(cls)]
    for key in values:
        if key not in known:
            close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise ParameterError(key, values[key], f"unknown key; {hint}known keys: {known}")


@functools.cache
def field_docs(cls: type) -> dict[str, str]:
    """The docstring written under each field of the dataclass ``cls``, by name."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError):  # pragma: no cover - no source (frozen application)
        return {}
    body = tree.body[0].body
    docs = {}
    for node, following in zip(body, body[1:], strict=False):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(following, ast.Expr)
            and isinstance(following.value, ast.Constant)
            and isinstance(following.value.value, str)
        ):
            docs[node.target.id] = " ".join(following.value.value.split())
    return docs


def _toml_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(value)


def to_toml(obj: object, title: str, comments: bool = False) -> str:
    """The dataclass instance ``obj`` as a TOML document, one key per field.

    With ``comments`` each key is preceded by its field's docstring (meaning and unit).
    """
    docs = field_docs(type(obj)) if comments else {}
    lines = [f"# {title}"]
    for f in dataclasses.fields(obj):
        if f.name in docs:
            lines.append(f"# {docs[f.name]}")
        value = getattr(obj, f.name)
        if value is None:  # TOML has no None: the key is left out, and the default (None) kept
            lines.append(f"# {f.name} = (unset: None)")
        else:
            lines.append(f"{f.name} = {_toml_value(value)}")
    return "\n".join(lines) + "\n"


_Settings = TypeVar("_Settings", bound="TomlSettings")


class TomlSettings:
    """TOML in and out for a frozen dataclass of settings (a mixin).

    A subclass sets ``toml_title``, the comment line that heads its files.
    """

    toml_title = "flypar settings"

    def to_toml(self, comments: bool = False) -> str:
        """The settings as a TOML document, one key per field.

        With ``comments`` every key is preceded by its meaning and unit: a complete
        template to edit (``flypar params --template``, ``flypar gains --template``).
        """
        return to_toml(self, self.toml_title, comments)

    def save(self, path: str | Path) -> None:
        """Write the settings to ``path`` as TOML."""
        Path(path).write_text(self.to_toml())

    @classmethod
    def from_dict(cls: type[_Settings], values: dict) -> _Settings:
        """Build from a mapping of field names; unspecified fields keep their defaults.

        Raises
        ------
        ParameterError
            On an unknown key (with the nearest known one) or a bad value.
        """
        check_keys(cls, values)
        return cls(**values)

    @classmethod
    def load(cls: type[_Settings], path: str | Path) -> _Settings:
        """Read the settings from a TOML file (fields not in it keep their defaults).

        Raises
        ------
        ParameterError
            If the file is missing or not valid TOML (``field == "file"``), or on
            an unknown key or a bad value.
        """
        return cls.from_dict(read_toml(path))

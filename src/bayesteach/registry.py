"""Pick interchangeable parts by name; an unknown name lists the valid ones.

A lookup also accepts an *import path* ``package.module:Name`` (``Name`` may be dotted,
``package.module:Outer.Inner``), so a model, engine, teacher or selector written outside
the project is used exactly like a registered one::

    TEACHERS["shaping"]                 # registered
    TEACHERS["mypkg.teachers:Patient"]  # anything importable
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Mapping
from typing import Any, Generic, TypeVar

__all__ = ["Registry", "import_path", "is_import_path"]

T = TypeVar("T")


def is_import_path(name: str) -> bool:
    """Whether ``name`` is written as an import path (``module:attribute``)."""
    return ":" in name


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def import_path(path: str) -> Any:
    """The object named by ``path``, ``package.module:Name`` (``Name`` may be dotted).

    Raises
    ------
    KeyError
        With a one-line message naming what was not found: a malformed path, the module
        that could not be imported (and why), or the attribute missing from which module.
    """
    module_name, sep, attr_path = path.partition(":")
    module_name, attr_path = module_name.strip(), attr_path.strip()
    parts = attr_path.split(".")
    if (not sep or not module_name or not all(p.isidentifier() for p in parts)
            or not all(m.isidentifier() for m in module_name.split("."))):
        raise KeyError(f"bad import path {path!r}: expected package.module:Name")
    try:
        obj: Any = importlib.import_module(module_name)
    except Exception as exc:  # any failure to import is reported, in one line
        if isinstance(exc, ModuleNotFoundError) and exc.name is not None and (
                module_name == exc.name or module_name.startswith(exc.name + ".")):
            why = f"no module named {exc.name!r}"
        else:
            why = _one_line(f"{type(exc).__name__}: {exc}")
        raise KeyError(f"cannot import module {module_name!r} (from {path!r}): {why}") from exc
    where = module_name
    for part in parts:
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise KeyError(f"module {module_name!r} has no attribute {attr_path!r} "
                           f"({part!r} not found in {where})") from None
        where = f"{where}.{part}"
    return obj


class Registry(Mapping[str, T], Generic[T]):
    """A read-only name -> factory mapping whose lookup errors say what exists.

    ``registry[name]`` is a registered entry, or, when ``name`` is an import path
    ``package.module:Name``, the object it names (:func:`import_path`). Iteration,
    ``len`` and ``in`` see the registered names only.
    """

    def __init__(self, what: str, entries: dict[str, T]) -> None:
        self.what = what
        self._entries = dict(entries)

    def __getitem__(self, name: str) -> T:
        try:
            return self._entries[name]
        except KeyError:
            pass
        if isinstance(name, str) and is_import_path(name):
            return import_path(name)
        valid = ", ".join(sorted(self._entries))
        raise KeyError(f"unknown {self.what} {name!r}; valid: {valid}, "
                       "or an import path package.module:Name")

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    def __repr__(self) -> str:
        return f"Registry({self.what!r}, names={sorted(self._entries)})"

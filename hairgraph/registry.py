"""Finding node types: the built-in ``nodes/`` folder, ``HAIRGRAPH_NODE_PATH`` folders and the
``hairgraph.nodes`` entry-point group, in that order. Two types with one name are refused.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import importlib.util
import inspect
import os
import pkgutil
import sys
from pathlib import Path
from types import ModuleType

from .errors import DataError
from .node import Node

ENTRY_POINT_GROUP = "hairgraph.nodes"
BUILTIN_PACKAGE = "hairgraph_nodes"


class Registry:
    """Node types by name, each with the place it came from (``origin``)."""

    def __init__(self) -> None:
        self._types: dict[str, type[Node]] = {}

    # Lookup ------------------------------------------------------------------------------
    def get(self, name: str) -> type[Node] | None:
        return self._types.get(name)

    def names(self) -> list[str]:
        return sorted(self._types)

    def __contains__(self, name: str) -> bool:
        return name in self._types

    # Registration ------------------------------------------------------------------------
    def add(self, cls: type[Node], origin: str) -> None:
        """Register ``cls``; refuse a second type with the same name."""
        existing = self._types.get(cls.name)
        if existing is not None and existing is not cls:
            raise DataError(
                f"node type '{cls.name}' is defined twice: in {existing.origin} and in {origin}"
            )
        cls.origin = origin
        self._types[cls.name] = cls

    def add_module(self, module: ModuleType, origin: str | None = None) -> None:
        """Register every Node subclass defined in ``module`` (and its submodules if a package)."""
        for cls in _node_classes(module):
            self.add(cls, origin or getattr(module, "__file__", None) or module.__name__)
        if hasattr(module, "__path__"):
            for info in pkgutil.iter_modules(module.__path__):
                if info.name.startswith("_"):
                    continue
                sub = _import(f"{module.__name__}.{info.name}")
                for cls in _node_classes(sub):
                    self.add(cls, sub.__file__ or sub.__name__)

    def add_folder(self, folder: Path) -> None:
        """Register node types from every ``*.py`` file in ``folder`` (not starting with _)."""
        if not folder.is_dir():
            raise DataError(f"node folder does not exist: {folder}", field="HAIRGRAPH_NODE_PATH")
        tag = hashlib.sha1(str(folder.resolve()).encode()).hexdigest()[:10]
        for path in sorted(folder.glob("*.py")):
            if path.name.startswith("_"):
                continue
            name = f"hairgraph_user_nodes_{tag}.{path.stem}"
            module = sys.modules.get(name) or _import_file(name, path)
            for cls in _node_classes(module):
                self.add(cls, str(path))

    def add_entry_points(self) -> None:
        """Register node types published through the ``hairgraph.nodes`` entry-point group."""
        for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
            if ep.value.split(":")[0] == BUILTIN_PACKAGE:
                continue  # the built-in package is loaded first, as the search path's head
            try:
                obj = ep.load()
            except Exception as exc:  # a broken plug-in must not hide which one it is
                raise DataError(f"cannot load node plug-in {ep.name} ({ep.value}): {exc}",
                               field=f"entry point {ENTRY_POINT_GROUP}") from exc
            origin = f"entry point {ep.name} = {ep.value}"
            if inspect.ismodule(obj):
                self.add_module(obj, origin)
            elif inspect.isclass(obj) and issubclass(obj, Node):
                self.add(obj, origin)
            else:
                raise DataError(f"entry point {ep.name} ({ep.value}) is neither a module nor "
                               f"a Node subclass", field=f"entry point {ENTRY_POINT_GROUP}")


def node_path_folders(env: dict | None = None) -> list[Path]:
    """Folders listed in ``HAIRGRAPH_NODE_PATH`` (``os.pathsep``-separated), in order."""
    value = (env if env is not None else os.environ).get("HAIRGRAPH_NODE_PATH", "")
    return [Path(p) for p in value.split(os.pathsep) if p.strip()]


def build_registry(extra_folders: list[Path] | None = None, entry_points: bool = True) -> Registry:
    """A registry of the built-in nodes, then ``HAIRGRAPH_NODE_PATH``, then entry points."""
    reg = Registry()
    reg.add_module(_import(BUILTIN_PACKAGE))
    for folder in node_path_folders() + list(extra_folders or []):
        reg.add_folder(folder)
    if entry_points:
        reg.add_entry_points()
    return reg


#: A registry to use instead of the built one (tests and embedding tools set it).
_DEFAULT: Registry | None = None
_BUILT: dict[str, Registry] = {}


def default_registry() -> Registry:
    """The process-wide registry, built on first use, and built again when
    ``HAIRGRAPH_NODE_PATH`` has changed since (a test, a tool embedding hairgraph)."""
    if _DEFAULT is not None:
        return _DEFAULT
    path = os.environ.get("HAIRGRAPH_NODE_PATH", "")
    if path not in _BUILT:
        _BUILT[path] = build_registry()
    return _BUILT[path]


def _node_classes(module: ModuleType) -> list[type[Node]]:
    return [
        obj
        for obj in vars(module).values()
        if inspect.isclass(obj)
        and issubclass(obj, Node)
        and obj is not Node
        and obj.__module__ == module.__name__
        and not getattr(obj, "abstract", False)
    ]


def _import(name: str) -> ModuleType:
    try:
        return importlib.import_module(name)
    except DataError:
        raise
    except Exception as exc:
        raise DataError(f"cannot import node module {name}: {type(exc).__name__}: {exc}") from exc


def _import_file(name: str, path: Path) -> ModuleType:
    package = name.rsplit(".", 1)[0]
    if package not in sys.modules:
        sys.modules[package] = ModuleType(package)
        sys.modules[package].__path__ = [str(path.parent)]
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[name]
        raise DataError(f"cannot load node file: {type(exc).__name__}: {exc}",
                       file=str(path)) from exc
    return module

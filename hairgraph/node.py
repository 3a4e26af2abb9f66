"""The node contract: a node type declares its ports and params once, and computes.

A node type is a subclass of :class:`Node` with class attributes ``version``, ``inputs``,
``outputs`` and ``params`` and a :meth:`Node.compute` method. The engine validates params
against the declarations, derives the cache key (see :mod:`hairgraph.cache`) and hands
``compute`` a :class:`Context` with resolved inputs and params. ``compute`` returns a dict of
output values; the engine writes them. A node never writes outside ``ctx.workdir``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from .params import Param, params_schema


@dataclass(frozen=True)
class Input:
    """An input port: ``name``, artifact ``type`` (e.g. ``Strands``) and a one-line doc."""

    name: str
    type: str
    doc: str = ""
    optional: bool = False


@dataclass(frozen=True)
class Output:
    """An output port: ``name``, artifact ``type`` and a one-line doc."""

    name: str
    type: str
    doc: str = ""


@dataclass
class Context:
    """What ``compute`` receives.

    Attributes
    ----------
    node : the node's name in the graph.
    inputs : input values by port name (loaded artifacts, overrides composed).
    params : resolved params by name (paths absolute).
    workdir : a private folder for this cook; extra files written here (pictures, reports)
        are kept in the cache entry and copied to the run's output folder as
        ``<node>.<filename>``.
    progress : ``progress(fraction in [0, 1], status="")`` reports progress of this node.
    memo : ``memo(parts: dict, build: (folder: Path) -> None) -> Path`` caches one piece of a
        long computation (e.g. one example of a database build) under a key made of
        ``parts`` plus the node type and version: ``build`` runs only if that piece is not
        stored yet, into a temporary folder renamed into place when it returns. A cook that
        is killed part-way resumes from the pieces already stored.
    """

    node: str
    inputs: dict[str, Any]
    params: dict[str, Any]
    workdir: Path
    progress: Callable[..., None] = field(default=lambda fraction, status="": None)
    memo: Callable[[dict, Callable[[Path], None]], Path] | None = None
    memo_store: Any = None  # the engine's cache (None: pieces live in workdir only)
    memo_prefix: dict = field(default_factory=dict)  # node type and version, for memo keys

    def __post_init__(self) -> None:
        if self.memo is None:
            self.memo = self._uncached_memo

    def memo_folder(self, parts: dict) -> Path:
        """Where the memo piece for ``parts`` lives (in the cache, or in ``workdir``)."""
        from .cache import canonical_json, sha256

        key = sha256(canonical_json({**self.memo_prefix, **parts}))
        if self.memo_store is not None:
            return self.memo_store.root / "memo" / key[:2] / key
        return self.workdir / ".memo" / key[:16]

    def _uncached_memo(self, parts: dict, build: Callable[[Path], None]) -> Path:
        folder = self.memo_folder(parts)
        if not (folder / "entry.json").exists():
            folder.mkdir(parents=True, exist_ok=True)
            build(folder)
            (folder / "entry.json").write_text("{}")
        return folder

    def memo_map(self, pieces: list[tuple[dict, tuple]], fn: Callable[..., None],
                 workers: int = 2, label: str = "") -> list[Path]:
        """Like :attr:`memo` for many pieces at once, built in parallel worker processes.

        ``pieces`` are ``(parts, args)``: piece i is built by ``fn(folder, *args_i)`` (``fn``
        a module-level function, ``args`` picklable) unless stored already. Progress is
        reported as pieces finish. Returns the pieces' folders in order.
        """
        from .parallel import memo_map

        return memo_map(self, pieces, fn, workers=workers, label=label)

    def _uncached_memo(self, parts: dict, build: Callable[[Path], None]) -> Path:
        import hashlib
        import json

        name = hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode())
        folder = self.workdir / ".memo" / name.hexdigest()[:16]
        if not (folder / ".done").exists():
            folder.mkdir(parents=True, exist_ok=True)
            build(folder)
            (folder / ".done").write_text("")
        return folder

    def extra_file(self, name: str) -> Path:
        """Path for an extra output file named ``name`` inside ``workdir``."""
        return self.workdir / name


class Node:
    """Base class of node types. Subclasses declare:

    - ``name``: the type name used in graph files (defaults to the class name);
    - ``version``: an int, bumped whenever results change (it is part of the cache key);
    - ``inputs``, ``outputs``: lists of :class:`Input` / :class:`Output`;
    - ``params``: a list of :class:`~hairgraph.params.Param`;
    - a docstring whose first line says what the node does.
    """

    name: ClassVar[str] = ""
    version: ClassVar[int] = 1
    inputs: ClassVar[list[Input]] = []
    outputs: ClassVar[list[Output]] = []
    params: ClassVar[list[Param]] = []
    #: Where the registry found this type (module file or entry point); set by the registry.
    origin: ClassVar[str] = ""

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        if "name" not in cls.__dict__ or not cls.__dict__["name"]:
            cls.name = cls.__name__

    def compute(self, ctx: Context) -> dict[str, Any]:  # pragma: no cover - abstract
        raise NotImplementedError

    # Declarations, looked up by name -------------------------------------------------------
    @classmethod
    def param(cls, name: str) -> Param | None:
        return next((p for p in cls.params if p.name == name), None)

    @classmethod
    def input(cls, name: str) -> Input | None:
        return next((p for p in cls.inputs if p.name == name), None)

    @classmethod
    def output(cls, name: str) -> Output | None:
        return next((p for p in cls.outputs if p.name == name), None)

    @classmethod
    def summary(cls) -> str:
        doc = (cls.__doc__ or "").strip()
        return doc.splitlines()[0] if doc else ""

    @classmethod
    def params_schema(cls) -> dict:
        """JSON Schema of this type's params, generated from the declarations."""
        schema = params_schema(cls.params)
        schema["title"] = f"{cls.name} params (version {cls.version})"
        return schema

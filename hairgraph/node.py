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
from typing import TYPE_CHECKING, Any, ClassVar

from .params import Param, params_schema

if TYPE_CHECKING:
    from .memo import MemoStore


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


@dataclass(frozen=True)
class Resources:
    """What one cook of a node type asks of a farm host (a job bundle's ``hostRequirements``).

    Attributes
    ----------
    cores : CPU cores one cook keeps busy. A node type with a ``workers`` param wants
        ``max(cores, workers)`` (see :func:`hairgraph.farm.steps.host_cores`).
    memory_mb : resident memory (MiB) of a cook at the default sizes, or None if not known.
    cheap : a cook takes seconds, not minutes, at the default sizes, on one core: a farm
        submission with ``--chain-cheap`` may run it in one task with its neighbours.
    """

    cores: int = 1
    memory_mb: int | None = None
    cheap: bool = False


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
    input_keys : the cache key of each connected input (what the node would read), so a
        memoised piece can be keyed on some inputs only (e.g. a projection of the database
        that must not be rebuilt when only the strokes change).
    memo_store : where memoised pieces live (the cache's store, or one inside ``workdir``).
    memo_prefix : the node type and version, part of every piece's name.
    pieces : None, or the indices of the pieces to build: the first :meth:`memo_map` then
        builds only those (indices past its last piece are skipped) and raises
        :class:`~hairgraph.parallel.PiecesBuilt` instead of returning, so the cook stops
        there (a farm task building a share of a fan-out node; see :meth:`Node.fan_out`).
    """

    node: str
    inputs: dict[str, Any]
    params: dict[str, Any]
    workdir: Path
    progress: Callable[..., None] = field(default=lambda fraction, status="": None)
    input_keys: dict[str, str] = field(default_factory=dict)
    memo_store: MemoStore | None = None
    memo_prefix: dict = field(default_factory=dict)
    pieces: frozenset[int] | None = None

    def __post_init__(self) -> None:
        if self.memo_store is None:
            from .memo import MemoStore

            self.memo_store = MemoStore(self.workdir / ".memo")

    def memo_parts(self, parts: dict, shared: bool = False) -> dict:
        """The full name of a piece: ``parts`` plus the node type and version (not for a
        ``shared`` piece, whose ``parts`` carry their own version)."""
        return dict(parts) if shared else {**self.memo_prefix, **parts}

    def memo_folder(self, parts: dict, shared: bool = False) -> Path:
        """Where the memo piece for ``parts`` lives (built or not)."""
        return self.memo_store.folder(self.memo_parts(parts, shared))

    def memo(self, parts: dict, build: Callable[[Path], None], shared: bool = False) -> Path:
        """Cache one piece of a long computation (e.g. one example of a database build).

        ``build(folder)`` runs only if the piece named by ``parts`` (plus the node type and
        version) is not stored yet, into a temporary folder committed when it returns. A cook
        that is killed part-way resumes from the pieces already stored. Returns the folder.
        A ``shared`` piece is named by ``parts`` alone, so every node type that needs the same
        piece (the standard head) finds one copy; its ``parts`` must then name what it is
        and the version of the code that builds it.
        """
        return self.memo_store.get(self.memo_parts(parts, shared), build)

    def memo_map(self, pieces: list[tuple[dict, tuple]], fn: Callable[..., None],
                 workers: int = 2, label: str = "") -> list[Path]:
        """Like :meth:`memo` for many pieces at once, built in parallel worker processes.

        ``pieces`` are ``(parts, args)``: piece i is built by ``fn(folder, *args_i)`` (``fn``
        a module-level function, ``args`` picklable) unless stored already. Progress is
        reported as pieces finish. Returns the pieces' folders in order.
        """
        from .parallel import memo_map

        return memo_map(self, pieces, fn, workers=workers, label=label)

    def extra_file(self, name: str) -> Path:
        """Path for an extra output file named ``name`` inside ``workdir``."""
        return self.workdir / name


class Node:
    """Base class of node types. Subclasses declare:

    - ``name``: the type name used in graph files (defaults to the class name);
    - ``version``: an int, bumped whenever results change (it is part of the cache key);
    - ``inputs``, ``outputs``: lists of :class:`Input` / :class:`Output`;
    - ``params``: a list of :class:`~hairgraph.params.Param`;
    - optionally ``resources`` (:class:`Resources`: cores, memory, cheap) for farm hosts and
      :meth:`fan_out` for a node that builds its result in pieces with ``ctx.memo_map``;
    - a docstring whose first line says what the node does.
    """

    name: ClassVar[str] = ""
    version: ClassVar[int] = 1
    inputs: ClassVar[list[Input]] = []
    outputs: ClassVar[list[Output]] = []
    params: ClassVar[list[Param]] = []
    resources: ClassVar[Resources] = Resources()
    #: Where the registry found this type (module file or entry point); set by the registry.
    origin: ClassVar[str] = ""

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        if "name" not in cls.__dict__ or not cls.__dict__["name"]:
            cls.name = cls.__name__

    def compute(self, ctx: Context) -> dict[str, Any]:  # pragma: no cover - abstract
        raise NotImplementedError

    @classmethod
    def validate(cls, params: dict[str, Any], inputs: dict[str, str | None]) -> None:
        """Checks across params and inputs, run by ``hairgraph check`` before anything cooks.

        ``params`` are the resolved values; ``inputs`` maps every input port to the type of
        what is connected to it, or None. Raise :class:`~hairgraph.errors.DataError` with
        ``field="params.<name>"`` (or ``inputs.<port>``) for a combination that cannot cook,
        e.g. a method that needs an input that is not connected. Each param alone is already
        checked against its declaration.
        """

    @classmethod
    def unused_inputs(cls, params: dict[str, Any]) -> set[str]:
        """Input ports the node does not read with these (resolved) params, e.g. the seeds of
        a method that is not selected. The graph disconnects them when it is loaded, so what
        feeds them is not cooked for this node, is not in its cache key and does not count
        for cycles (a graph may wire both methods and pick one with a param)."""
        return set()

    @classmethod
    def data_files(cls, params: dict[str, Any]) -> list[Path]:
        """Model and data files the node reads beyond its path params (a landmark model,
        a detector's cascades, a catalogue's source) for these params. Their contents enter
        the cache key, so replacing one re-cooks the node."""
        return []

    @classmethod
    def fan_out(cls, params: dict[str, Any], inputs: dict[str, int | None]) -> int | None:
        """How many pieces a cook with these params builds through ``ctx.memo_map`` (the
        count, or an upper bound), known before anything cooks; None: it does not fan out.

        A farm submission runs such a node as tasks that each build a range of the pieces
        (``hairgraph run --node NAME --pieces 0-9``), then one task that cooks the node
        from the stored pieces. ``inputs`` maps each connected input port to the
        ``fan_out`` of the node connected to it (None if that one does not fan out), for a
        node with one piece per upstream piece.
        """
        return None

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

"""The cook engine: keys, cache hits and misses, cooking in order, the run's output folder.

``Cooker(graph, ...).run()`` cooks every node (or one ``target`` and what it needs) in
topological order, reusing cache entries whose key matches, and writes the run's folder:
one file per node output (``<node>.<output><suffix>``), extra files as ``<node>.<name>``,
the review stage ``hair.usda`` and the cook report ``cook.json``. A farm task may cook into
the cache alone (no output folder), or build only some pieces of a fan-out node
(``pieces``: see :meth:`hairgraph.node.Node.fan_out`).
"""

from __future__ import annotations

import contextlib
import os
import resource
import shutil
import tempfile
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import psutil

from . import __version__
from .artifacts import artifact_type, copy_export
from .atomic import atomic_write_text
from .cache import (
    CACHE_MODES,
    ENTRY_FILE,
    Cache,
    canonical_json,
    digest_path,
    digest_tree,
    digest_with_references,
    node_key,
    output_key,
    sha256,
    using_digest_store,
)
from .errors import DataError
from .graph import _SCHEME, Graph, NodeSpec
from .node import Context, Node
from .parallel import PiecesBuilt
from .progress import Reporter

REVIEW_STAGE = "hair.usda"
REPORT = "cook.json"


@dataclass
class NodeResult:
    """One node's line in ``cook.json``."""

    node: str
    type: str
    status: str  # "cooked", "cached", or "pieces" (some pieces built, the node not cooked)
    seconds: float
    peak_memory_mb: float
    key: str
    outputs: dict[str, str] = field(default_factory=dict)  # output -> file in the run folder
    extras: list[str] = field(default_factory=list)


def default_cache_dir(graph_path: Path) -> Path:
    """``HAIRGRAPH_CACHE`` if set, else ``.hairgraph/cache`` next to the graph file."""
    env = os.environ.get("HAIRGRAPH_CACHE")
    return Path(env) if env else graph_path.parent / ".hairgraph" / "cache"


class Cooker:
    """Cooks one validated graph against one cache.

    ``pieces``: build only these pieces of the run's target node (its first
    ``ctx.memo_map``) and stop there; :attr:`pieces_built` then says what was built.
    """

    def __init__(self, graph: Graph, cache_dir: Path | None = None, mode: str = "auto",
                 reporter: Reporter | None = None,
                 pieces: frozenset[int] | None = None) -> None:
        if mode not in CACHE_MODES:
            raise DataError(f"unknown cache mode {mode!r} (use {', '.join(CACHE_MODES)})",
                           field="--cache-mode")
        self.graph = graph
        self.cache = Cache(cache_dir or default_cache_dir(graph.path))
        self.mode = mode
        self.reporter = reporter or Reporter()
        self.pieces = pieces
        self.pieces_built: PiecesBuilt | None = None
        self._target: str | None = None
        self._keys: dict[str, str] = {}
        self._override_digests: dict[str, str | None] = {}
        self._located: dict[str, Path] = {}  # node -> folder holding its output files
        self._loaded: dict[str, Any] = {}  # output key -> loaded value
        self._scratch: Path | None = None
        # File digests persist in the cache (not a result: every mode but off may use it).
        self._digests = (None if mode == "off"
                         else self.cache.digest_store(writable=mode != "read"))

    # Keys ---------------------------------------------------------------------------------
    def key(self, name: str) -> str:
        """The cook key of node ``name`` (digesting the files it reads, once per run)."""
        if name not in self._keys:
            spec = self.graph.nodes[name]
            with using_digest_store(self._digests):
                self._keys[name] = cook_key(spec.type, spec.params, self.input_keys(spec))
        return self._keys[name]

    def input_keys(self, spec: NodeSpec) -> dict[str, str]:
        return {port: output_key(self.key(up), out, self.override_digest(up))
                for port, (up, out) in sorted(spec.inputs.items())}

    def override_digest(self, name: str) -> str | None:
        """Digest of node ``name``'s override layers (which output each is for) and every
        layer they pull in; None without overrides."""
        if name not in self._override_digests:
            overrides = self.graph.nodes[name].overrides
            if not overrides:
                self._override_digests[name] = None
            else:
                from .usd_io import layer_dependencies

                parts = []
                for port, layer in sorted(overrides.items()):
                    try:
                        deps = layer_dependencies(layer)
                    except DataError as exc:
                        raise exc.with_context(node=name, field="override") from None
                    with using_digest_store(self._digests):
                        parts.append(f"{port}:{digest_tree(deps)}")
                self._override_digests[name] = (parts[0].split(":", 1)[1] if len(parts) == 1
                                                else sha256(canonical_json(parts)))
        return self._override_digests[name]

    def is_cached(self, name: str) -> bool:
        return self.mode in ("auto", "read") and self.cache.lookup(self.key(name)) is not None

    # Cooking ------------------------------------------------------------------------------
    def run(self, out_dir: Path | None, target: str | None = None) -> list[NodeResult]:
        """Cook ``target`` and what it needs (default: every node); fill ``out_dir``.

        Every node is cooked (into the cache) before anything is placed in ``out_dir``, so a
        node that fails leaves the folder as the previous run left it: all old or all new.
        ``out_dir`` None cooks into the cache only (farm tasks that would race on one
        folder). With ``pieces`` the target's last result has status ``pieces`` and no
        folder is filled.
        """
        if self.pieces is not None and (target is None or self.mode not in ("auto", "write")):
            raise DataError("selected pieces are built into the cache for one node: give "
                            "--node NAME, with cache mode auto or write", field="--pieces")
        self._target = target
        names = self.graph.needed_for(target) if target else list(self.graph.order)
        if out_dir is not None:
            self._refuse_overrides_in(out_dir)
        self.cache.clean_stale_tmp()
        results: list[NodeResult] = []
        try:
            for i, name in enumerate(names):
                results.append(self._cook_reporting(name, i, len(names)))
            if out_dir is not None and self.pieces_built is None:
                self._fill_run_folder(out_dir, results, target)
        finally:
            self.reporter.done()
            if self._scratch is not None:
                shutil.rmtree(self._scratch, ignore_errors=True)
        return results

    def _cook_reporting(self, name: str, i: int, total: int) -> NodeResult:
        spec = self.graph.nodes[name]
        self.reporter.status(f"{name} ({spec.type.name}) [{i + 1}/{total}]")
        base, span = i / total, 1.0 / total

        def report(fraction: float, text: str = "") -> None:
            self.reporter.progress(base + span * min(max(fraction, 0.0), 1.0),
                                   f"{name}: {text}" if text else name)

        result = self._cook_one(spec, report)
        if spec.overrides and result.status in ("cooked", "cached"):
            self._read_composed(spec)
        self.reporter.progress((i + 1) / total, f"{name}: {result.status}")
        return result

    def _read_composed(self, spec: NodeSpec) -> None:
        """Read the node's overridden outputs with their layers composed (kept for downstream
        nodes), so that a bad override layer fails this run even when no node reads it."""
        for output in spec.overrides:
            self._load(spec.name, output)

    def _fill_run_folder(self, out_dir: Path, results: list[NodeResult], target) -> None:
        """Place every output, the review stage and, last, ``cook.json`` in ``out_dir``;
        remove what an earlier run placed there that this run does not produce."""
        out_dir.mkdir(parents=True, exist_ok=True)
        previous = _read_report(out_dir / REPORT)
        for result in results:
            self._export(self.graph.nodes[result.node], result, out_dir, previous)
        self._write_review(out_dir, results, previous)
        _remove_stale(out_dir, previous, results)
        self._write_report(out_dir, results, target)

    def _refuse_overrides_in(self, out_dir: Path) -> None:
        """hairgraph never writes an override layer: refuse an output folder holding one."""
        folder = out_dir.resolve()
        for spec in self.graph.nodes.values():
            for layer in spec.overrides.values():
                if layer.resolve().is_relative_to(folder):
                    raise DataError(
                        f"the output folder {out_dir} holds this node's override layer "
                        f"{layer}; a run rewrites its output folder, so keep override "
                        "layers outside it (copy the layer elsewhere and name that copy)",
                        node=spec.name, field="override", line=spec.line)

    def _cook_one(self, spec: NodeSpec, report) -> NodeResult:
        if self.pieces is not None and spec.name == self._target:
            return self._cook_pieces(spec, report)
        key = self.key(spec.name)
        if self.mode in ("auto", "read"):
            manifest = self.cache.lookup(key)
            if manifest is not None:
                if self.mode == "auto":  # "read" never writes the cache, not even a time
                    self.cache.touch(key)
                self._located[spec.name] = self.cache.entry_dir(key)
                return _result(spec, "cached", 0.0, 0.0, key, manifest)
        if self.mode in ("read", "off"):  # cook without touching the cache
            if self._scratch is None:
                self._scratch = Path(tempfile.mkdtemp(prefix="hairgraph-"))
            folder = self._scratch / spec.name
            folder.mkdir()
            manifest, seconds, peak = self._compute(spec, key, folder, report)
            self._located[spec.name] = folder
            return _result(spec, "cooked", seconds, peak, key, manifest)
        with self.cache.lock(key):
            if self.mode == "auto":
                manifest = self.cache.lookup(key)  # cooked by another process meanwhile?
                if manifest is not None:
                    self._located[spec.name] = self.cache.entry_dir(key)
                    return _result(spec, "cached", 0.0, 0.0, key, manifest)
            tmp = self.cache.begin(key)
            try:
                manifest, seconds, peak = self._compute(spec, key, tmp, report)
                self._located[spec.name] = self.cache.commit(key, tmp, manifest)
            except BaseException:
                self.cache.discard(tmp)
                raise
        return _result(spec, "cooked", seconds, peak, key, manifest)

    def _cook_pieces(self, spec: NodeSpec, report) -> NodeResult:
        """Build the selected pieces of ``spec`` into the memo store, not the node itself
        (cooked later from every stored piece), and without the node's lock: the tasks
        building the other pieces run at the same time."""
        key = self.key(spec.name)
        manifest = self.cache.lookup(key)
        if manifest is not None:
            self.cache.touch(key)
            self._located[spec.name] = self.cache.entry_dir(key)
            return _result(spec, "cached", 0.0, 0.0, key, manifest)
        tmp_root = self.cache.root / "tmp"
        tmp_root.mkdir(parents=True, exist_ok=True)
        folder = Path(tempfile.mkdtemp(prefix=f"pieces-{key[:16]}-", dir=tmp_root))
        start = time.perf_counter()
        try:
            self._compute(spec, key, folder, report)
        except PiecesBuilt as done:
            self.pieces_built = done
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        if self.pieces_built is None:
            raise DataError(f"{spec.type.name} builds no pieces (no ctx.memo_map): cook it "
                            "without --pieces", node=spec.name, field="--pieces")
        return NodeResult(node=spec.name, type=spec.type.name, status="pieces",
                          seconds=round(time.perf_counter() - start, 4), peak_memory_mb=0.0,
                          key=key)

    def _compute(self, spec: NodeSpec, key: str, folder: Path, report):
        inputs = {port: self._load(up, out) for port, (up, out) in spec.inputs.items()}
        store = self.cache.memo_store() if self.mode in ("auto", "write") else None
        ctx = Context(node=spec.name, inputs=inputs, params=dict(spec.params),
                      workdir=folder, progress=report, input_keys=self.input_keys(spec),
                      memo_store=store,
                      memo_prefix={"type": spec.type.name, "version": spec.type.version},
                      pieces=self.pieces if spec.name == self._target else None)
        provenance = {
            "node": spec.name, "type": spec.type.name, "version": spec.type.version,
            "params": spec.params, "inputs": self.input_keys(spec), "cacheKey": key,
            "hairgraphVersion": __version__,
        }
        start = time.perf_counter()
        with _PeakMemory() as peak:
            try:
                values = spec.type().compute(ctx)
            except DataError as exc:
                raise spec.place_error(self._name_override(spec, exc), self.graph.path) from None
            outputs = self._write_outputs(spec, values, folder, provenance)
        seconds = time.perf_counter() - start
        produced = {o["file"] for o in outputs.values()} | {ENTRY_FILE}
        # Dot-files are a node's private working files (e.g. ".memo"), not results.
        extras = sorted(p.name for p in folder.iterdir() if p.name not in produced
                        and not p.name.startswith("."))
        manifest = {
            "key": key, "node": spec.name, "type": spec.type.name,
            "version": spec.type.version, "outputs": outputs, "extras": extras,
            "seconds": round(seconds, 4), "peak_memory_mb": round(peak.mb, 1),
            "hairgraph_version": __version__, "created": time.time(),
        }
        return manifest, seconds, peak.mb

    def _name_override(self, spec: NodeSpec, exc: DataError) -> DataError:
        """``exc`` (a node rejecting input ``inputs.<port>``) with, when that input is an
        upstream node's output composed with an override layer, the layer and what it
        authors on which prims: the edit there is the likely cause."""
        field = exc.field or ""
        port = field.removeprefix("inputs.")
        ref = spec.inputs.get(port) if field.startswith("inputs.") else None
        override = self.graph.nodes[ref[0]].override_of(ref[1]) if ref else None
        if override is None:
            return exc
        up = ref[0]
        from .usd_io import authored_properties

        edits = "; ".join(f"{prim}: {', '.join(props)}"
                          for prim, props in authored_properties(override).items())
        exc.message = (f"{exc.message} (input {port} is node '{up}' composed with the "
                       f"override layer {override}, which authors {edits or 'nothing'})")
        return exc

    def _write_outputs(self, spec: NodeSpec, values, folder: Path, provenance: dict) -> dict:
        declared = {o.name: o for o in spec.type.outputs}
        if not isinstance(values, dict) or set(values) != set(declared):
            got = sorted(values) if isinstance(values, dict) else type(values).__name__
            raise RuntimeError(f"{spec.type.name}.compute returned {got}, "
                               f"expected outputs {sorted(declared)}")
        outputs = {}
        for name, decl in declared.items():
            kind = artifact_type(decl.type)
            filename = f"{name}{kind.suffix}"
            kind.write(values[name], folder / filename, dict(provenance, output=name))
            outputs[name] = {"file": filename, "type": decl.type}
            # Keep the value for downstream nodes unless it must be re-read: an override
            # composes over it, it is a folder that points into this (temporary) cook dir,
            # or its written form is lossy (downstream sees what a cache hit would give).
            keep = spec.override_of(name) is None and kind.suffix != "" and kind.exact
            self._loaded[output_key(provenance["cacheKey"], name,
                                    self.override_digest(spec.name))] = (
                values[name] if keep else None)
        return outputs

    def _load(self, node: str, output: str):
        okey = output_key(self.key(node), output, self.override_digest(node))
        value = self._loaded.get(okey)
        if value is None:
            spec = self.graph.nodes[node]
            kind = artifact_type(spec.type.output(output).type)
            path = self._located[node] / f"{output}{kind.suffix}"
            override = spec.override_of(output)
            overrides = [override] if override and kind.composable else []
            try:
                value = kind.read(path, overrides)
            except DataError as exc:
                raise exc.with_context(node=node, field="override" if overrides
                                       else f"outputs.{output}") from None
            self._loaded[okey] = value
        return value

    # The run folder -----------------------------------------------------------------------
    def _export(self, spec: NodeSpec, result: NodeResult, out_dir: Path, previous: dict):
        folder = self._located[spec.name]
        before = previous.get("nodes", {}).get(spec.name, {})
        fresh = before.get("key") == result.key
        for name, filename in list(result.outputs.items()):
            kind = artifact_type(spec.type.output(name).type)
            dest = f"{spec.name}.{filename}"
            self._place(folder / filename, out_dir / dest, fresh, kind.export)
            result.outputs[name] = dest
        for i, extra in enumerate(result.extras):
            dest = f"{spec.name}.{extra}"
            self._place(folder / extra, out_dir / dest, fresh, None)
            result.extras[i] = dest

    def _place(self, src: Path, dest: Path, fresh: bool, export) -> None:
        if fresh and dest.exists() and (src.is_dir() or dest.stat().st_size == src.stat().st_size):
            return  # already placed by an earlier run from the same cache entry
        if src.is_dir() and self.mode in ("auto", "write"):
            _link_folder(src, dest)  # cache entries are immutable: a link, not a GB copy
            return
        (export or copy_export)(src, dest)

    def _write_review(self, out_dir: Path, results: list[NodeResult], previous: dict) -> None:
        """The review stage: every output's ``review`` hook says which slot it fills."""
        variants, slots, sources = [], {}, {}
        for r in results:
            spec = self.graph.nodes[r.node]
            for name, dest in r.outputs.items():
                kind = artifact_type(spec.type.output(name).type)
                part = kind.review(out_dir / dest) if kind.review else None
                if part is None:
                    continue
                if part.role == "variant":
                    override = spec.override_of(name)
                    overrides = [override] if override and kind.composable else []
                    label = r.node if len(r.outputs) == 1 else f"{r.node}_{name}"
                    variants.append((label, part.layer, overrides))
                    sources[label] = {"node": r.node, "file": dest, "cacheKey": r.key,
                                      "overrides": [str(o) for o in overrides]}
                elif part.role not in slots:  # the first camera, head and photo
                    slots[part.role] = part.layer
                    sources[part.role] = {"node": r.node, "cacheKey": r.key,
                                          "file": str(part.layer.relative_to(out_dir))}
        if not variants:
            return
        path = out_dir / REVIEW_STAGE
        selected = self._final_variant(variants)
        metadata = {"graph": str(self.graph.path), "graphName": self.graph.name,
                    "params": self.graph.params, "sources": sources}
        self._review_key = sha256(canonical_json([metadata, selected]))
        if previous.get("review_key") == self._review_key and path.exists():
            return
        from .review import write_review_stage

        write_review_stage(path, variants, selected=selected, slots=slots, metadata=metadata)

    def _final_variant(self, variants) -> str:
        names = [v[0] for v in variants]
        for ref in self.graph.outputs.values():
            if ref[0] in names:
                return ref[0]
        return names[-1]

    def _write_report(self, out_dir: Path, results: list[NodeResult], target) -> None:
        report = {
            "graph": str(self.graph.path), "name": self.graph.name, "target": target,
            "cache": str(self.cache.root), "cache_mode": self.mode,
            "hairgraph_version": __version__,
            "review_key": getattr(self, "_review_key", None),
            "nodes": {r.node: asdict(r) for r in results},
            "cooked": sum(r.status == "cooked" for r in results),
            "cached": sum(r.status == "cached" for r in results),
            "seconds": round(sum(r.seconds for r in results), 4),
            "peak_memory_mb": round(_rss_high_water_mb(), 1),
        }
        import json

        atomic_write_text(out_dir / REPORT, json.dumps(report, indent=1))


def cook_key(node_type: type[Node], params: dict[str, Any], input_keys: dict[str, str]) -> str:
    """The cache key of one cook of ``node_type`` (Gaffer's hash contract): its type and
    version, every param that affects the result (files named by path params as digests of
    exactly the files the node reads), the keys of its inputs and the digest of the model
    and data files it declares (``Node.data_files``). Scheduling params stay out."""
    key_params = {}
    for decl in node_type.params:
        if not decl.affects_result:
            continue
        value = params[decl.name]
        if decl.type == "path" and value is not None and not _SCHEME.match(value):
            value = {"digest": digest_with_references(value) if decl.references
                     else digest_path(value, decl.path_kind, decl.suffixes)}
        key_params[decl.name] = value
    files = node_type.data_files(params)
    data = digest_tree([Path(f) for f in files], root=None) if files else None
    return node_key(node_type.name, node_type.version, key_params, input_keys, data)


def _link_folder(src: Path, dest: Path) -> None:
    """Point ``dest`` at the cached folder ``src`` with a symlink, replacing what was there."""
    tmp = dest.with_name(f".tmp-{dest.name}")
    with contextlib.suppress(FileNotFoundError):
        tmp.unlink()
    tmp.symlink_to(src.resolve(), target_is_directory=True)
    if dest.is_dir() and not dest.is_symlink():
        shutil.rmtree(dest)
    os.replace(tmp, dest)


def _result(spec: NodeSpec, status: str, seconds: float, peak: float, key: str,
            manifest: dict) -> NodeResult:
    return NodeResult(
        node=spec.name, type=spec.type.name, status=status, seconds=round(seconds, 4),
        peak_memory_mb=round(peak, 1), key=key,
        outputs={name: o["file"] for name, o in manifest["outputs"].items()},
        extras=list(manifest.get("extras", [])),
    )


def _remove_stale(out_dir: Path, previous: dict, results: list[NodeResult]) -> None:
    """Delete files an earlier run placed in ``out_dir`` that this run did not produce."""
    placed = {name for r in results for name in [*r.outputs.values(), *r.extras]}
    for node in previous.get("nodes", {}).values():
        for name in [*node.get("outputs", {}).values(), *node.get("extras", [])]:
            stale = out_dir / name
            if name in placed or Path(name).name != name:
                continue  # still ours, or not a plain file name (never leave out_dir)
            with contextlib.suppress(FileNotFoundError):
                if stale.is_dir() and not stale.is_symlink():
                    shutil.rmtree(stale)
                else:
                    stale.unlink()


def _read_report(path: Path) -> dict:
    import json

    with contextlib.suppress(OSError, ValueError):
        return json.loads(path.read_text())
    return {}


def _rss_high_water_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _resident_mb() -> float:
    """Resident memory of this process and every process it started (workers), MB."""
    try:
        me = psutil.Process()
        total = me.memory_info().rss
        for child in me.children(recursive=True):
            with contextlib.suppress(psutil.Error):
                total += child.memory_info().rss
        return total / 2**20
    except psutil.Error:
        return _rss_high_water_mb()


class _PeakMemory:
    """Samples resident memory (this process plus its workers) while a node computes."""

    def __init__(self, interval_s: float = 0.01) -> None:
        self.interval = interval_s
        self.mb = 0.0
        self._stop = threading.Event()

    @staticmethod
    def _rss() -> float:
        return _resident_mb()

    def _watch(self) -> None:
        while not self._stop.wait(self.interval):
            self.mb = max(self.mb, self._rss())

    def __enter__(self) -> _PeakMemory:
        self.mb = self._rss()
        self._thread = threading.Thread(target=self._watch, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        self.mb = max(self.mb, self._rss())

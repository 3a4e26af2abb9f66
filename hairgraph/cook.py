"""The cook engine: keys, cache hits and misses, cooking in order, the run's output folder.

``Cooker(graph, ...).run()`` cooks every node (or one ``target`` and what it needs) in
topological order, reusing cache entries whose key matches, and writes the run's folder:
one file per node output (``<node>.<output><suffix>``), extra files as ``<node>.<name>``,
the review stage ``hair.usda`` and the cook report ``cook.json``.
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
)
from .errors import DataError
from .graph import _SCHEME, Graph, NodeSpec
from .node import Context
from .progress import Reporter

REVIEW_STAGE = "hair.usda"
REPORT = "cook.json"


@dataclass
class NodeResult:
    """One node's line in ``cook.json``."""

    node: str
    type: str
    status: str  # "cooked" or "cached"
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
    """Cooks one validated graph against one cache."""

    def __init__(self, graph: Graph, cache_dir: Path | None = None, mode: str = "auto",
                 reporter: Reporter | None = None) -> None:
        if mode not in CACHE_MODES:
            raise DataError(f"unknown cache mode {mode!r} (use {', '.join(CACHE_MODES)})",
                           field="--cache-mode")
        self.graph = graph
        self.cache = Cache(cache_dir or default_cache_dir(graph.path))
        self.mode = mode
        self.reporter = reporter or Reporter()
        self._keys: dict[str, str] = {}
        self._override_digests: dict[str, str | None] = {}
        self._located: dict[str, Path] = {}  # node -> folder holding its output files
        self._loaded: dict[str, Any] = {}  # output key -> loaded value
        self._scratch: Path | None = None

    # Keys ---------------------------------------------------------------------------------
    def key(self, name: str) -> str:
        """The cook key of node ``name`` (digesting the files it reads, once per run)."""
        if name not in self._keys:
            spec = self.graph.nodes[name]
            self._keys[name] = node_key(spec.type.name, spec.type.version,
                                        self._key_params(spec), self.input_keys(spec))
        return self._keys[name]

    def input_keys(self, spec: NodeSpec) -> dict[str, str]:
        return {port: output_key(self.key(up), out, self.override_digest(up))
                for port, (up, out) in sorted(spec.inputs.items())}

    def override_digest(self, name: str) -> str | None:
        """Digest of node ``name``'s override layer and every layer it pulls in."""
        if name not in self._override_digests:
            override = self.graph.nodes[name].override
            if override is None:
                self._override_digests[name] = None
            else:
                from .usd_io import layer_dependencies

                try:
                    deps = layer_dependencies(override)
                except DataError as exc:
                    raise exc.with_context(node=name, field="override") from None
                self._override_digests[name] = digest_tree(deps)
        return self._override_digests[name]

    @staticmethod
    def _key_params(spec: NodeSpec) -> dict:
        out = {}
        for decl in spec.type.params:
            value = spec.params[decl.name]
            if decl.type == "path" and value is not None and not _SCHEME.match(value):
                value = {"digest": digest_with_references(value) if decl.references
                         else digest_path(value, decl.path_kind)}
            out[decl.name] = value
        return out

    def is_cached(self, name: str) -> bool:
        return self.mode in ("auto", "read") and self.cache.lookup(self.key(name)) is not None

    # Cooking ------------------------------------------------------------------------------
    def run(self, out_dir: Path, target: str | None = None) -> list[NodeResult]:
        """Cook ``target`` and what it needs (default: every node); fill ``out_dir``."""
        names = self.graph.needed_for(target) if target else list(self.graph.order)
        out_dir.mkdir(parents=True, exist_ok=True)
        previous = _read_report(out_dir / REPORT)
        self.cache.clean_stale_tmp()
        results: list[NodeResult] = []
        try:
            for i, name in enumerate(names):
                spec = self.graph.nodes[name]
                self.reporter.status(f"{name} ({spec.type.name}) [{i + 1}/{len(names)}]")
                base, span = i / len(names), 1.0 / len(names)

                def report(fraction: float, text: str = "", _b=base, _s=span, _n=name) -> None:
                    self.reporter.progress(_b + _s * min(max(fraction, 0.0), 1.0),
                                           f"{_n}: {text}" if text else _n)

                result = self._cook_one(spec, report)
                self._export(spec, result, out_dir, previous)
                results.append(result)
                self.reporter.progress((i + 1) / len(names), f"{name}: {result.status}")
            self._write_review(out_dir, results, previous)
            self._write_report(out_dir, results, target)
        finally:
            self.reporter.done()
            if self._scratch is not None:
                shutil.rmtree(self._scratch, ignore_errors=True)
        return results

    def _cook_one(self, spec: NodeSpec, report) -> NodeResult:
        key = self.key(spec.name)
        if self.mode in ("auto", "read"):
            manifest = self.cache.lookup(key)
            if manifest is not None:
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

    def _compute(self, spec: NodeSpec, key: str, folder: Path, report):
        inputs = {port: self._load(up, out) for port, (up, out) in spec.inputs.items()}
        memo, store = None, None
        prefix = {"type": spec.type.name, "version": spec.type.version}
        if self.mode in ("auto", "write"):
            store = self.cache

            def memo(parts: dict, build, _p=prefix):
                return self.cache.memo({**_p, **parts}, build)
        ctx = Context(node=spec.name, inputs=inputs, params=dict(spec.params),
                      workdir=folder, progress=report, memo=memo, memo_store=store,
                      memo_prefix=prefix)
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
                raise exc.with_context(node=spec.name) from None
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
            # composes over it, or it is a folder that points into this (temporary) cook dir.
            keep = not spec.override and kind.suffix != ""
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
            overrides = [spec.override] if spec.override and kind.composable else []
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
        variants, keys, camera = [], [], None
        for r in results:
            spec = self.graph.nodes[r.node]
            for name, dest in r.outputs.items():
                if spec.type.output(name).type == "Camera" and camera is None:
                    camera = out_dir / dest
                    keys.append(["camera", dest, r.key])
                if spec.type.output(name).type == "Strands":
                    overrides = [spec.override] if spec.override else []
                    label = r.node if len(r.outputs) == 1 else f"{r.node}_{name}"
                    variants.append((label, out_dir / dest, overrides))
                    keys.append([label, dest, [str(o) for o in overrides], r.key])
        if not variants:
            return
        path = out_dir / REVIEW_STAGE
        selected = self._final_variant(variants)
        self._review_key = sha256(canonical_json([keys, selected]))
        if previous.get("review_key") == self._review_key and path.exists():
            return
        from .review import write_review_stage

        write_review_stage(path, variants, selected=selected, camera_layer=camera)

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


def _read_report(path: Path) -> dict:
    import json

    with contextlib.suppress(OSError, ValueError):
        return json.loads(path.read_text())
    return {}


def _rss_high_water_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _statm_pages(pid) -> int:
    try:
        with open(f"/proc/{pid}/statm") as f:
            return int(f.read().split()[1])
    except (FileNotFoundError, ProcessLookupError, IndexError, ValueError):
        return 0  # a worker that just exited


def _child_pids() -> list[str]:
    """Direct children of this process (e.g. database workers), from /proc."""
    pids: list[str] = []
    for task in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{task}/children") as f:
                pids += f.read().split()
        except OSError:
            continue
    return pids


class _PeakMemory:
    """Samples resident memory (this process plus its workers) while a node computes."""

    def __init__(self, interval_s: float = 0.01) -> None:
        self.interval = interval_s
        self.mb = 0.0
        self._stop = threading.Event()
        self._page_mb = os.sysconf("SC_PAGE_SIZE") / 2**20

    def _rss(self) -> float:
        """Resident memory of this process and its worker processes, MB."""
        try:
            total = _statm_pages("self")
            for child in _child_pids():
                total += _statm_pages(child)
            return total * self._page_mb
        except OSError:
            return _rss_high_water_mb()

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

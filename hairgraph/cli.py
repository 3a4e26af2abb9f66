"""The ``hairgraph`` command line (DESIGN §4).

Exit codes: 0 success, 2 bad input (graph, params, files, data), 1 internal failure.
Errors are one line on stderr; ``--debug`` adds the traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import traceback
from pathlib import Path

from . import __version__
from .errors import DataError, UserPathError

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT = 0, 1, 2

DESCRIPTION = """\
hairgraph: single-view 3D hair modelling (Hu et al. 2015) as a graph of cached nodes.
Graphs are YAML files; every curve result is a USD BasisCurves layer in millimetres.
"""

EPILOG = """\
examples:
  hairgraph run pipelines/demo.yaml            cook the demo graph into out/
  hairgraph run g.yaml -p photo=me.png -o res  override a graph parameter, write to res/
  hairgraph check g.yaml                       validate a graph without cooking
  hairgraph nodes Resample                     document one node type
  hairgraph validate out/*.usdc                check USD layers
  hairgraph view out/resample.hair.usdc        render a preview PNG
  hairgraph view out/hair.usda --camera        the run's hair over its photo
  hairgraph convert Bangs.data bangs.usdc      convert a hair file to a USD layer
  hairgraph run g.yaml --wedge photo='p/*.jpg' one run per photo, into out/<photo>/
  hairgraph submit g.yaml --bundle b/          an Open Job Description job bundle
  hairgraph export skin.usdc hair.ply          write strands for a DCC (docs/exports.md)
  hairgraph edit pipelines/single_view.yaml    draw strokes in a browser (docs/editor.md)
  hairgraph cache prune g.yaml                 keep only what g.yaml's cook uses now

exit codes: 0 ok, 2 bad input (graph, params, files, data), 1 internal error.
"""


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        return args.func(args) or EXIT_OK
    except DataError as exc:
        _fail(args, f"error: {exc}")
        return EXIT_BAD_INPUT
    except OSError as exc:
        if exc.filename is None:  # not about a path the user chose: ours
            return _internal(args, exc)
        _fail(args, f"error: {UserPathError.from_os_error(exc, exc.filename)}")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("hairgraph: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return EXIT_OK
    except Exception as exc:  # anything else is our bug: say so, briefly
        return _internal(args, exc)


def _internal(args, exc: BaseException) -> int:
    _fail(args, f"internal error: {type(exc).__name__}: {exc}"
          + ("" if args.debug else " (run with --debug for the traceback)"))
    return EXIT_INTERNAL


def _user_path(text: str) -> Path:
    """A path argument; refused here when no file system could take it."""
    if "\0" in text:
        raise argparse.ArgumentTypeError(f"{text!r}: a path cannot contain a NUL byte")
    return Path(text)


class _Parser(argparse.ArgumentParser):
    """argparse with hairgraph's error contract: one line on stderr, exit code 2."""

    def error(self, message: str):
        print(f"hairgraph: error: {self.prog}: {' '.join(message.split())} "
              f"(see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def _fail(args, message: str) -> None:
    if getattr(args, "debug", False):
        traceback.print_exc()
    line = " ".join(message.split())
    print(f"hairgraph: {line}", file=sys.stderr)
    if getattr(args, "progress", None) == "openjd":  # the OpenJD stdout protocol
        print(f"openjd_fail: {line}", flush=True)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="hairgraph", description=DESCRIPTION, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"hairgraph {__version__}")
    common = _Parser(add_help=False)
    common.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(title="commands", metavar="COMMAND", parser_class=_Parser)
    _add_graph_commands(sub, [common])
    _add_layer_commands(sub, [common])
    _add_artist_commands(sub, [common])
    return parser


def _graph_args(p) -> None:
    """The GRAPH argument and -p NAME=VALUE of the commands that load a graph."""
    p.add_argument("graph", type=_user_path, help="the graph file (YAML)")
    p.add_argument("-p", "--param", action="append", default=[], metavar="NAME=VALUE",
                   help="set a graph parameter (repeatable); paths are relative to "
                        "the current folder")


def _add_graph_commands(sub, common: list[argparse.ArgumentParser]) -> None:
    """run, submit, check, summary, nodes, graph."""
    from .farm import commands as farm

    p = sub.add_parser("run", parents=common, help="cook a graph",
                       description="Cook a graph (or one node and what it needs), reusing "
                                   "cached results, and write the results to the output folder.")
    _graph_args(p)
    p.add_argument("-o", "--out", type=_user_path, default=Path("out"),
                   help="output folder (default: out)")
    p.add_argument("--cache", type=_user_path, default=None,
                   help="cache folder (default: $HAIRGRAPH_CACHE or .hairgraph/cache next "
                        "to the graph file)")
    p.add_argument("--cache-mode", default="auto", choices=["auto", "read", "write", "off"],
                   help="auto: use and fill the cache; read: use it, never write it; write: "
                        "always cook and refresh it; off: ignore it")
    p.add_argument("--node", default=None, help="cook only this node and what it needs")
    p.add_argument("--progress", default="auto", choices=["auto", "bar", "openjd", "none"],
                   help="progress display: a bar on a terminal (auto), OpenJD stdout lines "
                        "for farm schedulers, or none")
    farm.add_run_options(p, _user_path)
    p.set_defaults(func=_cmd_run)

    p = farm.add_submit_parser(sub, common, _graph_args, _user_path)
    p.set_defaults(func=_cmd_submit)

    p = sub.add_parser("check", parents=common, help="validate a graph without cooking")
    _graph_args(p)
    p.set_defaults(func=_cmd_check)

    p = sub.add_parser("summary", parents=common,
                       help="cook order, and whether each node's result is cached")
    _graph_args(p)
    p.add_argument("--cache", type=_user_path, default=None, help="cache folder (as for run)")
    p.set_defaults(func=_cmd_summary)

    p = sub.add_parser("nodes", parents=common, help="list node types with ports and params")
    p.add_argument("type", nargs="?", help="document only this node type")
    p.add_argument("--schema", action="store_true",
                   help="print the JSON Schema of the params (generated from the declarations)")
    p.set_defaults(func=_cmd_nodes)

    p = sub.add_parser("graph", parents=common, help="print the graph as dot or mermaid")
    _graph_args(p)
    p.add_argument("--format", default="dot", choices=["dot", "mermaid"])
    p.set_defaults(func=_cmd_graph)


def _add_layer_commands(sub, common: list[argparse.ArgumentParser]) -> None:
    """validate, view, convert, export, formats, db, styles."""
    p = sub.add_parser("validate", parents=common,
                       help="USD validation plus hairgraph's curve checks, one line per problem")
    p.add_argument("layers", nargs="+", type=_user_path, metavar="LAYER")
    p.set_defaults(func=_cmd_validate)

    p = sub.add_parser("view", parents=common,
                       help="render a curves layer or a review stage (hair.usda) to a PNG")
    p.add_argument("layer", type=_user_path)
    p.add_argument("-o", "--out", type=_user_path, default=None,
                   help="PNG to write (default: LAYER with .png)")
    p.add_argument("--override", type=_user_path, action="append", default=[],
                   help="override layer composed over LAYER (repeatable, strongest first)")
    p.add_argument("--color-by", default="exampleId",
                   help="per-strand primvar choosing colours (default exampleId)")
    p.add_argument("--size", type=int, nargs=2, default=[1024, 1024], metavar=("W", "H"),
                   help="image size in px, each side at most 8192 (views side by side count "
                        "together)")
    p.add_argument("--head", type=_user_path, default=None,
                   help="a head mesh layer drawn under the strands (e.g. a database's head.usdc)")
    p.add_argument("--views", default="front",
                   help="comma-separated views side by side: front, side, back, right, top")
    p.add_argument("--camera", action="store_true",
                   help="render a review stage (hair.usda) through its /Camera over its photo, "
                        "at the photo's size (--size and --views do not apply)")
    p.add_argument("--variant", default=None,
                   help="the review stage's variant to show (default: the stage's selection)")
    p.set_defaults(func=_cmd_view)

    p = sub.add_parser("convert", parents=common,
                       help="convert a hair file (any supported format) to a hairgraph USD layer")
    p.add_argument("source", type=_user_path, help="hair file: see `hairgraph formats`")
    p.add_argument("dest", type=_user_path, help="USD layer to write (.usdc or .usda)")
    p.add_argument("--scale", type=float, default=1.0,
                   help="multiply coordinates by this (e.g. 1000 for metres to mm)")
    p.set_defaults(func=_cmd_convert)

    p = sub.add_parser("export", parents=common,
                       help="write a strand layer as .hair, .data, .ply or USD for a DCC",
                       description="Write a strand layer in the format of OUT's extension "
                                   "(.hair, .data, .ply, .usd/.usda/.usdc); for USD, --flavor "
                                   "picks a DCC's conventions. See docs/exports.md.")
    p.add_argument("layer", type=_user_path, help="strand layer (USD BasisCurves)")
    p.add_argument("out", type=_user_path, help="file to write; its extension is the format")
    p.add_argument("--flavor", default=None,
                   help="USD only: plain (default; hairgraph's mm, Y up), blender (m, Z up), "
                        "houdini (m or cm, Y up) or unreal (groom primvars, cm, Z up)")
    p.add_argument("--units", default=None, choices=["mm", "cm", "m"],
                   help="units of the file (default: the flavour's, or mm; m for .data)")
    p.set_defaults(func=_cmd_export)

    p = sub.add_parser("formats", parents=common, help="list the hair file formats read")
    p.set_defaults(func=_cmd_formats)

    p = sub.add_parser("db", parents=common, help="inspect a hairstyle database")
    dbsub = p.add_subparsers(title="db commands", metavar="DBCOMMAND")
    q = dbsub.add_parser("info", parents=common, help="what a database holds")
    q.add_argument("path", type=_user_path, help="database folder (with database.json)")
    q.set_defaults(func=_cmd_db_info)

    p = sub.add_parser("styles", parents=common,
                       help="list the procedural hairstyle catalogue")
    p.set_defaults(func=_cmd_styles)

    p = sub.add_parser("cache", parents=common,
                       help="what a cook cache holds; prune what is no longer used")
    csub = p.add_subparsers(title="cache commands", metavar="CACHECOMMAND")
    q = csub.add_parser("info", parents=common, help="sizes, the largest items, last uses",
                        description="Sizes of the cache's areas, its entries and memo pieces "
                                    "grouped by the node type that made them, and when each "
                                    "group was last used; with GRAPH, its cache and how much "
                                    "of it the graph's current cook uses.")
    _cache_args(q, "GRAPH", "?")
    q.set_defaults(func=_cmd_cache_info)
    q = csub.add_parser("prune", parents=common, help="remove what has not been used lately",
                        description="Remove the entries and memo pieces not used for "
                                    "--unused-days days (a cook marks an item used when it "
                                    "reuses it), except the entries the given graphs' current "
                                    "cooks use. Never removes an item used in the last 10 "
                                    "minutes or held by a running cook. With graphs and no "
                                    "--unused-days, keeps only what those graphs use now: in "
                                    "a shared cache (a farm's) name every graph to keep, and "
                                    "try --dry-run first.")
    _cache_args(q, "GRAPH", "*")
    q.add_argument("--unused-days", type=float, default=None, metavar="DAYS",
                   help="remove what was not used for this many days (required without a "
                        "graph; default with graphs: 0)")
    q.add_argument("--dry-run", action="store_true", help="say what would go; remove nothing")
    q.set_defaults(func=_cmd_cache_prune)


def _add_artist_commands(sub, common: list[argparse.ArgumentParser]) -> None:
    """override, edit, warmup."""
    p = sub.add_parser("override", parents=common,
                       help="write a ready-to-edit override layer for a node's curves",
                       description="Write a USD layer of `over` prims for NODE's curve "
                                   "output, with a comment block saying what to author, and "
                                   "add it to the graph (--add) or print the line to add. "
                                   "Cooks NODE first if its result is not cached.")
    _graph_args(p)
    p.add_argument("node", metavar="NODE", help="the node whose curves the layer overrides")
    p.add_argument("--output", default=None, metavar="PORT",
                   help="the curve output (default: the node's only one)")
    p.add_argument("-o", "--out", type=_user_path, required=True, metavar="FILE.usda",
                   help="the override layer to write")
    p.add_argument("--add", action="store_true",
                   help="insert `override: FILE` into the node's entry of the graph file")
    p.add_argument("--force", action="store_true", help="replace FILE if it exists")
    p.add_argument("--cache", type=_user_path, default=None, help="cache folder (as for run)")
    p.set_defaults(func=_cmd_override)

    p = sub.add_parser("edit", parents=common,
                       help="the browser stroke editor with live retrieval and preview",
                       description="Serve a local web page for the graph's photo: draw "
                                   "strokes root to tip, see per stroke the retrieved example "
                                   "and strand and, within about a second, the preview "
                                   "combination (8 mm fields, about 2,000 strands) over the "
                                   "photo and from the side and back; undo, delete, pin a "
                                   "stroke to an example; Save writes the SVG the graph's "
                                   "Strokes node reads, Cook runs the whole graph. Cooks the "
                                   "photo, camera, database and mask through the cache first. "
                                   "Listens on 127.0.0.1 only unless --host says otherwise; "
                                   "writes only inside the graph's folder and the cache. "
                                   "See docs/editor.md.")
    _graph_args(p)
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=int, default=8765,
                   help="port to listen on (default 8765; 0 picks a free one)")
    p.add_argument("--cache", type=_user_path, default=None, help="cache folder (as for run)")
    p.set_defaults(func=_cmd_edit)

    p = sub.add_parser("warmup", parents=common,
                       help="compile hairgraph's kernels now (once per machine)",
                       description="Cook a toy-sized copy of the demo graph in a temporary "
                                   "folder so that numba compiles every kernel once and "
                                   "caches it next to the sources; `make install` runs it, "
                                   "so that a first real cook (or farm task) does not spend "
                                   "a minute compiling. Writes nothing else.")
    p.set_defaults(func=_cmd_warmup)


def _cache_args(p, metavar: str, nargs: str) -> None:
    """The graph(s), -p and --cache of ``hairgraph cache`` commands."""
    p.add_argument("graphs", nargs=nargs, type=_user_path, metavar=metavar,
                   help="graph file(s): the cache is the first one's (as for run) unless "
                        "--cache is given")
    p.add_argument("-p", "--param", action="append", default=[], metavar="NAME=VALUE",
                   help="a graph parameter, for the graphs' current cook keys")
    p.add_argument("--cache", type=_user_path, default=None, help="the cache folder")


def _cache_target(args) -> tuple[Path, list]:
    """The cache folder of a ``hairgraph cache`` command and its graphs, loaded."""
    from .cook import default_cache_dir
    from .graph import load_graph

    graphs = args.graphs if isinstance(args.graphs, list) else (
        [] if args.graphs is None else [args.graphs])
    loaded = [load_graph(g, _parse_params(args.param)) for g in graphs]
    if args.cache is None and not loaded:
        raise DataError("name a graph (its cache) or --cache DIR", field="--cache")
    root = args.cache or default_cache_dir(loaded[0].path)
    if not root.is_dir():
        raise DataError("no cache there (not a folder)", file=str(root), field="--cache")
    return root, loaded


def _cmd_cache_info(args) -> int:
    from .cache_admin import current_keys, info_lines

    root, graphs = _cache_target(args)
    current = current_keys(graphs[0], root) if graphs else None
    print("\n".join(info_lines(root, current)))
    return EXIT_OK


def _cmd_cache_prune(args) -> int:
    from .cache import Cache
    from .cache_admin import current_keys, prune, prune_lines

    root, graphs = _cache_target(args)
    days = args.unused_days
    if days is None and not graphs:
        raise DataError("say how old: --unused-days DAYS (or name the graphs whose current "
                        "cooks to keep)", field="--unused-days")
    if days is not None and not days >= 0:
        raise DataError(f"must be >= 0, got {days}", field="--unused-days")
    keep = set().union(*(current_keys(g, root) for g in graphs))
    removed, busy = prune(root, 86400.0 * (days or 0.0), keep, dry_run=args.dry_run)
    if not args.dry_run:
        Cache(root).clean_stale_tmp()
    print("\n".join(prune_lines(removed, busy, args.dry_run)))
    return EXIT_OK


def _parse_params(items: list[str]) -> dict[str, str]:
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise DataError(f"expected NAME=VALUE, got {item!r}", field="-p")
        out[name.strip()] = value
    return out


def _load(args, params: dict[str, str] | None = None):
    from .graph import load_graph
    from .limits import ENV_VAR, memory_budget

    if os.environ.get(ENV_VAR):
        memory_budget()  # a bad limit is reported before anything is loaded

    return load_graph(args.graph, _parse_params(args.param) if params is None else params)


def _cmd_run(args) -> int:
    params = _parse_params(args.param)
    if args.wedge:
        from .farm.commands import run_wedged

        return run_wedged(args, params,
                          lambda values, out: _run_once(args, {**params, **values}, out))
    _run_once(args, params, args.out)
    return EXIT_OK


def _run_once(args, params: dict[str, str], out: Path) -> None:
    """One ``run``: cook into the cache, fill ``out`` (not with --cache-only or --pieces)."""
    from .cook import Cooker
    from .farm.commands import describe_pieces, pieces_of
    from .progress import make_reporter

    graph = _load(args, params)
    if args.node is not None and args.node not in graph.nodes:
        raise DataError(f"no node named '{args.node}' (nodes: {', '.join(graph.nodes)})",
                       file=str(args.graph), field="--node")
    cooker = Cooker(graph, cache_dir=args.cache, mode=args.cache_mode,
                    reporter=make_reporter(args.progress), pieces=pieces_of(args))
    results = cooker.run(None if args.cache_only else out, target=args.node)
    stream = sys.stderr if args.progress == "openjd" else sys.stdout
    if cooker.pieces_built is not None:
        print(describe_pieces(args.node, cooker.pieces_built), file=stream)
        return
    cooked = sum(r.status == "cooked" for r in results)
    seconds = sum(r.seconds for r in results)
    where = "the cache" if args.cache_only else f"{out}/"
    print(f"hairgraph: {len(results)} nodes, {cooked} cooked, {len(results) - cooked} cached, "
          f"{seconds:.2f} s of cooking; results in {where}", file=stream)


def _cmd_submit(args) -> int:
    from .farm.commands import submit

    return submit(args, _parse_params(args.param))


def _cmd_override(args) -> int:
    from .override_layer import override_command

    return override_command(args, _load(args), _parse_params(args.param))


def _cmd_edit(args) -> int:
    from .editor.server import run_editor

    if not 0 <= args.port <= 65535:
        raise DataError(f"must be 0..65535, got {args.port}", field="--port")
    return run_editor(args.graph, _parse_params(args.param), args.host, args.port, args.cache)


def _cmd_warmup(args) -> int:
    import tempfile
    import time
    from importlib import resources

    from .cook import Cooker
    from .graph import load_graph
    from .progress import make_reporter

    start = time.perf_counter()
    with resources.as_file(resources.files("hairgraph") / "data" / "warmup.yaml") as path, \
            tempfile.TemporaryDirectory(prefix="hairgraph-warmup-") as tmp:
        cooker = Cooker(load_graph(path), cache_dir=Path(tmp) / "cache",
                        reporter=make_reporter("none"))
        cooker.run(Path(tmp) / "out")
    print(f"hairgraph: kernels compiled and cached in {time.perf_counter() - start:.0f} s")
    return EXIT_OK


def _cmd_check(args) -> int:
    graph = _load(args)
    print(f"{args.graph}: ok ({len(graph.nodes)} nodes: {' -> '.join(graph.order)})")
    return EXIT_OK


def _cmd_summary(args) -> int:
    from .cook import Cooker

    graph = _load(args)
    cooker = Cooker(graph, cache_dir=args.cache)
    width = max(len(n) for n in graph.order)
    for i, name in enumerate(graph.order, 1):
        spec = graph.nodes[name]
        state = "cached" if cooker.is_cached(name) else "to cook"
        inputs = ", ".join(f"{p}<-{u}.{o}" for p, (u, o) in spec.inputs.items())
        print(f"{i:3d}. {name:<{width}}  {spec.type.name:<16} {state:<8} "
              f"{cooker.key(name)[:12]}  {inputs}")
    return EXIT_OK


def _cmd_nodes(args) -> int:
    from .registry import default_registry

    reg = default_registry()
    names = reg.names()
    if args.type:
        if args.type not in reg:
            raise DataError(f"unknown node type '{args.type}' (known: {', '.join(names)})")
        names = [args.type]
    if args.schema:
        schemas = {n: reg.get(n).params_schema() for n in names}
        print(json.dumps(schemas[names[0]] if args.type else schemas, indent=2))
        return EXIT_OK
    for name in names:
        cls = reg.get(name)
        print(f"{name} (version {cls.version}) — {cls.summary()}")
        print(f"  from: {cls.origin}")
        for port in cls.inputs:
            print(f"  input  {port.name}: {port.type}{' (optional)' if port.optional else ''}"
                  f" — {port.doc}")
        for port in cls.outputs:
            print(f"  output {port.name}: {port.type} — {port.doc}")
        for param in cls.params:
            print(f"  param  {param.name}: {param.describe()} — {param.doc}")
        print()
    return EXIT_OK


def _cmd_graph(args) -> int:
    graph = _load(args)
    if args.format == "dot":
        print(f'digraph "{graph.name}" {{\n  rankdir=LR;\n  node [shape=box];')
        for name in graph.order:
            spec = graph.nodes[name]
            print(f'  "{name}" [label="{name}\\n{spec.type.name}"];')
            for port, (up, out) in spec.inputs.items():
                print(f'  "{up}" -> "{name}" [label="{out} → {port}"];')
        print("}")
    else:
        print("flowchart LR")
        for name in graph.order:
            spec = graph.nodes[name]
            print(f'  {name}["{name}<br/>{spec.type.name}"]')
            for port, (up, out) in spec.inputs.items():
                print(f"  {up} -->|{out} → {port}| {name}")
    return EXIT_OK


def _cmd_validate(args) -> int:
    from .validation import validate_layer

    bad = 0
    for layer in args.layers:
        if not layer.is_file():
            print(f"{layer}: file not found")
            bad += 1
            continue
        problems = validate_layer(layer)
        for problem in problems:
            print(problem)
        if problems:
            bad += 1
        else:
            print(f"{layer}: ok")
    if bad:
        print(f"hairgraph: {bad} of {len(args.layers)} layers have problems", file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_OK


def _cmd_view(args) -> int:
    from .usd_io import LayerError
    from .view import ViewError, check_image, render_stage

    views = tuple(v.strip() for v in args.views.split(",") if v.strip())
    try:  # before reading anything: a huge image would abort the process inside VTK
        if not args.camera:
            check_image(args.size, views)
    except ViewError as exc:
        exc.field = f"--{exc.field}"
        raise
    if not args.layer.is_file():
        raise DataError("file not found", file=str(args.layer))
    out = args.out or args.layer.with_suffix(".png")
    try:
        render_stage(args.layer, out, camera=args.camera, variant=args.variant,
                     overrides=args.override, size=tuple(args.size), color_by=args.color_by,
                     head_layer=args.head, views=views)
    except LayerError:
        raise  # its message names the file (the layer, an override or the head)
    except OSError as exc:
        raise UserPathError.from_os_error(exc, exc.filename or out) from None
    except DataError as exc:
        raise exc.with_context(file=str(args.layer)) from None
    print(out)
    return EXIT_OK


def _cmd_convert(args) -> int:
    import numpy as np

    from .formats import read_hair
    from .usd_io import write_strands

    if args.dest.suffix.lower() not in (".usdc", ".usda", ".usd"):
        raise DataError("the output must be a .usdc, .usda or .usd layer", file=str(args.dest))
    if not (np.isfinite(args.scale) and args.scale > 0):
        raise DataError(f"must be a positive number, got {args.scale}", field="--scale")
    try:
        hair = read_hair(args.source)
        if args.scale != 1.0:  # new arrays: a reader's arrays may be read-only views
            scale = np.float32(args.scale)
            hair.points = hair.points * scale
            if hair.widths is not None:
                hair.widths = hair.widths * scale
        write_strands(hair, args.dest, provenance={
            "type": "convert", "source": str(args.source), "scale": args.scale})
    except OSError as exc:
        raise UserPathError.from_os_error(exc, exc.filename or args.dest) from None
    print(f"{args.dest}: {hair.num_strands} strands, {hair.num_points} points "
          f"from {args.source}")
    return EXIT_OK


def _cmd_export(args) -> int:
    from .export import export_from_layer

    done = export_from_layer(args.layer, args.out, flavour=args.flavor, units=args.units)
    print(f"{args.out}: {done['strands']} strands, {done['points']} points "
          f"({done['flavour']}, {done['units']}, {done['up_axis']} up) from {args.layer}")
    return EXIT_OK


def _cmd_formats(args) -> int:
    from .formats import supported_formats

    for ext, description in sorted(supported_formats().items()):
        print(f"{ext:7s} {description}")
    return EXIT_OK


def _cmd_db_info(args) -> int:
    from .database import Database

    print(Database(args.path).summary())
    return EXIT_OK


def _cmd_styles(args) -> int:
    from .hair.styles import CATALOGUE

    for name in CATALOGUE:
        print(name)
    print(f"({len(CATALOGUE)} styles)", file=sys.stderr)
    return EXIT_OK


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

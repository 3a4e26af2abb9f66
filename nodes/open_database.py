"""OpenDatabase: an existing database folder, or the built-in procedural one."""

from hairgraph.node import Context, Node, Output
from hairgraph.params import Param
from hairgraph_nodes.build_database import build_params, database_params

BUILTIN = "builtin:procedural"


class OpenDatabase(Node):
    """Open a hairstyle database folder, or `builtin:procedural` (built on first use)."""

    version = 1
    outputs = [Output("database", "Database", "the database")]
    params = [
        Param("path", "path", default=BUILTIN, path_kind="any",
              doc="a database folder (with database.json), or builtin:procedural: every "
                  "catalogue style, built through the cache the first time it is used"),
    ] + database_params()

    def compute(self, ctx: Context) -> dict:
        from hairgraph.database import Database, build_database
        from hairgraph.errors import NodeFailure
        from hairgraph.examples import generate_examples
        from hairgraph.hair.styles import CATALOGUE

        p = ctx.params
        if p["path"] != BUILTIN:
            if p["path"].startswith("builtin:"):
                raise NodeFailure(f"unknown built-in database {p['path']} (there is "
                                  f"{BUILTIN})", field="params.path")
            return {"database": Database(p["path"])}
        ctx.progress(0.0, "building the built-in procedural database (first use)")
        examples = generate_examples(ctx, ctx.workdir / "examples", list(CATALOGUE),
                                     p["roots"], p["root_seed"], p["samples"], p["workers"],
                                     p["head"])
        db = build_database(examples, ctx.workdir / "database", build_params(p), ctx)
        return {"database": db}

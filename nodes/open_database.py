"""OpenDatabase: an existing database folder, or the built-in procedural one."""

from pathlib import Path

from hairgraph.database import MANIFEST
from hairgraph.errors import NodeFailure
from hairgraph.node import Context, Node, Output
from hairgraph.params import Param
from hairgraph_nodes._catalogue import catalogue_files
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

    @classmethod
    def data_files(cls, params: dict) -> list:
        """The style catalogue's source: editing a style re-cooks."""
        return catalogue_files() if params["path"] == BUILTIN else []

    @classmethod
    def validate(cls, params: dict, inputs: dict) -> None:
        path = params["path"]
        if path.startswith("builtin:") and path != BUILTIN:
            raise NodeFailure(f"unknown built-in database {path} (there is {BUILTIN})",
                              field="params.path")
        if not path.startswith("builtin:") and not (Path(path) / MANIFEST).is_file():
            raise NodeFailure(f"{path}: not a hairgraph database (no {MANIFEST}); build one "
                              "with pipelines/build_database.yaml", field="params.path")

    def compute(self, ctx: Context) -> dict:
        from hairgraph.database import Database, build_database
        from hairgraph.examples import generate_examples
        from hairgraph.hair.styles import CATALOGUE

        p = ctx.params
        if p["path"] != BUILTIN:
            return {"database": Database(p["path"])}
        ctx.progress(0.0, "building the built-in procedural database (first use)")
        examples = generate_examples(ctx, ctx.workdir / "examples", list(CATALOGUE),
                                     p["roots"], p["root_seed"], p["samples"], p["workers"],
                                     p["head"])
        db = build_database(examples, ctx.workdir / "database", build_params(p), ctx)
        return {"database": db}

"""JSON Schemas of the files users write by hand (installed as ``hairgraph_schemas``)."""

"""Built-in hairgraph node types, one module per type (installed as ``hairgraph_nodes``)."""

"""hairgraph: single-view hair modelling from a hairstyle database, as a node graph.

The engine (graph, nodes, cache, cook, USD I/O) lives in this package; the pure hair
algorithms live in :mod:`hairgraph.hair` (numpy in, numpy out; no USD, no YAML, no files).
"""

from ._compat import install as _install_compat

__version__ = "0.1.0"

_install_compat()

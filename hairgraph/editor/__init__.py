"""``hairgraph edit GRAPH``: the browser stroke editor with live retrieval and preview.

:mod:`~hairgraph.editor.session` holds one editing session (the graph's inputs, the strokes,
their retrieval, the preview, Save and Cook); :mod:`~hairgraph.editor.app` is the Starlette
application over it, :mod:`~hairgraph.editor.server` serves it with uvicorn; the page is
plain HTML/JS in ``static/`` (nothing fetched from elsewhere). See ``docs/editor.md``.
"""

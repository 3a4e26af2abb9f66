"""The editor's web application (Starlette): the page, its static files and a small JSON API
over one :class:`~hairgraph.editor.session.EditSession`.

Requests are refused before they reach the session when they could come from another site
or could hurt: a ``Host`` that is not the address the server was started on (DNS rebinding)
or an ``Origin`` / ``Sec-Fetch-Site`` of another site -> 403; a POST that is not JSON -> 415;
a body over :data:`MAX_BODY_BYTES` -> 413; malformed JSON (NaN and infinities included) or
fields of the wrong shape -> 400; a stroke the editor cannot use (one point, points outside
the image, too many points) -> 422. A refused request changes nothing, in memory or on disk.
"""

from __future__ import annotations

import base64
import json
import math
from importlib import resources

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from ..errors import DataError

#: Largest request body (bytes): a long pen stroke of 20,000 points is about 400 kB.
MAX_BODY_BYTES = 1 << 20
#: Most points in one stroke as drawn, and most strokes.
MAX_STROKE_POINTS = 20_000
MAX_STROKES = 500
_SECURITY_HEADERS = [
    (b"x-content-type-options", b"nosniff"),
    (b"x-frame-options", b"DENY"),
    (b"referrer-policy", b"no-referrer"),
    (b"content-security-policy",
     b"default-src 'self'; img-src 'self' data: blob:; style-src 'self'; script-src 'self'"),
]


class BadRequest(Exception):
    """A request refused with ``status`` and a one-line message."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status, self.message = status, message


class SameOrigin:
    """ASGI middleware: only requests addressed to this server, from its own page.

    ``allowed_hosts``: the ``Host`` values accepted (``127.0.0.1:8765``, ``localhost:8765``).
    """

    def __init__(self, app, allowed_hosts: set[str]) -> None:
        self.app, self.hosts = app, {h.lower() for h in allowed_hosts}
        self.origins = {f"http://{h}" for h in self.hosts}

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = {k.decode("latin-1").lower(): v.decode("latin-1")
                   for k, v in scope["headers"]}
        refusal = self._refusal(scope["method"], headers)
        if refusal is not None:
            response = JSONResponse({"error": refusal[1]}, status_code=refusal[0])
            return await response(scope, receive, _with_headers(send))
        await self.app(scope, receive, _with_headers(send))

    def _refusal(self, method: str, headers: dict) -> tuple[int, str] | None:
        if headers.get("host", "").lower() not in self.hosts:
            return 403, "this server only answers requests addressed to it by its own address"
        origin = headers.get("origin")
        if origin is not None and origin.lower() not in self.origins:
            return 403, f"requests from other origins are refused ({origin})"
        if headers.get("sec-fetch-site") == "cross-site":
            return 403, "cross-site requests are refused"
        if method == "POST":
            kind = headers.get("content-type", "").split(";")[0].strip().lower()
            if kind != "application/json":
                return 415, "POST bodies must be application/json"
            length = headers.get("content-length")
            if length is not None and (not length.isdigit() or int(length) > MAX_BODY_BYTES):
                return 413, f"request body over {MAX_BODY_BYTES:,} bytes"
        return None


def _with_headers(send):
    async def wrapped(message) -> None:
        if message["type"] == "http.response.start":
            message = {**message, "headers": [*message.get("headers", []),
                                              *_SECURITY_HEADERS]}
        await send(message)
    return wrapped


# -------------------------------------------------------------------------------- requests


async def read_json(request: Request) -> dict:
    """The request's JSON object; :class:`BadRequest` 413 past MAX_BODY_BYTES (counted as
    it streams, whatever Content-Length said) and 400 for anything but a JSON object."""
    body = bytearray()
    async for chunk in request.stream():
        body += chunk
        if len(body) > MAX_BODY_BYTES:
            raise BadRequest(413, f"request body over {MAX_BODY_BYTES:,} bytes")
    if not body:
        return {}

    def constant(name: str):
        raise BadRequest(400, f"{name} is not a number the editor accepts")

    try:
        doc = json.loads(body.decode("utf-8"), parse_constant=constant)
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        raise BadRequest(400, "the body is not valid JSON") from None
    if not isinstance(doc, dict):
        raise BadRequest(400, "the body must be a JSON object")
    return doc


def stroke_points(doc: dict, image_size: tuple[int, int]) -> list[list[float]]:
    """``doc["points"]`` checked: 2..MAX_STROKE_POINTS pairs of finite numbers inside the
    image ([-0.5, W - 0.5] x [-0.5, H - 0.5]), not all the same point."""
    points = doc.get("points")
    if not isinstance(points, list):
        raise BadRequest(400, "'points' must be a list of [u, v] pairs")
    if len(points) > MAX_STROKE_POINTS:
        raise BadRequest(422, f"a stroke has at most {MAX_STROKE_POINTS:,} points, this one "
                              f"{len(points):,}")
    if len(points) < 2:
        raise BadRequest(422, "a stroke needs at least 2 points, root to tip")
    w, h = image_size
    for i, p in enumerate(points):
        if (not isinstance(p, list) or len(p) != 2
                or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in p)):
            raise BadRequest(400, f"point {i + 1} is not a pair of numbers")
        if not all(math.isfinite(c) for c in p):
            raise BadRequest(422, f"point {i + 1} is not finite")
        if not (-0.5 <= p[0] <= w - 0.5 and -0.5 <= p[1] <= h - 0.5):
            raise BadRequest(422, f"point {i + 1} ({p[0]:g}, {p[1]:g}) is outside the "
                                  f"{w}x{h} image")
    if all(p == points[0] for p in points):
        raise BadRequest(422, "a stroke needs at least 2 distinct points")
    return points


def _index(doc: dict) -> int:
    index = doc.get("index")
    if not isinstance(index, int) or isinstance(index, bool):
        raise BadRequest(400, "'index' must be an integer (0-based stroke)")
    return index


# ------------------------------------------------------------------------------------ app


def _b64(data: bytes) -> str:
    return base64.b64encode(data).decode("ascii")


def _guarded(handler):
    """``handler`` with BadRequest and DataError answered as JSON 4xx (one-line message)."""
    async def endpoint(request: Request):
        try:
            return await handler(request)
        except BadRequest as exc:
            return JSONResponse({"error": exc.message}, status_code=exc.status)
        except DataError as exc:
            return JSONResponse({"error": str(exc)}, status_code=422)
    return endpoint


class _Endpoints:
    """The API over one session; every handler validates, then runs the session's method in
    the thread pool (retrieval, preview and saving are blocking numpy work)."""

    def __init__(self, session, static) -> None:
        self.session, self.static = session, static
        photo = session.photo
        self.layers = {k: v for k, v in (("photo", photo.rgb), ("mask", photo.mask),
                                         ("pose", photo.pose)) if v is not None}
        self.encoded: dict[str, bytes] = {}

    async def page(self, request):
        return FileResponse(str(self.static / "index.html"),
                            headers={"cache-control": "no-store"})

    async def state(self, request):
        return JSONResponse(await run_in_threadpool(self.session.state))

    async def layer(self, request):
        from .render import encode_png

        name = request.path_params["name"]
        if name not in self.layers:
            raise BadRequest(404, f"no {name} layer for this graph")
        if name not in self.encoded:
            self.encoded[name] = await run_in_threadpool(encode_png, self.layers[name])
        return Response(self.encoded[name], media_type="image/png")

    async def add(self, request):
        doc = await read_json(request)
        if len(self.session.history.current) >= MAX_STROKES:
            raise BadRequest(422, f"at most {MAX_STROKES} strokes")
        points = stroke_points(doc, self.session.image_size)
        return JSONResponse(await run_in_threadpool(self.session.add_stroke, points))

    async def delete(self, request):
        index = _index(await read_json(request))
        return JSONResponse(await run_in_threadpool(self.session.delete_stroke, index))

    async def pin(self, request):
        doc = await read_json(request)
        example = doc.get("example")
        if example is not None and not isinstance(example, str):
            raise BadRequest(400, "'example' must be an example name or null")
        return JSONResponse(await run_in_threadpool(self.session.pin_stroke, _index(doc),
                                                    example))

    async def undo(self, request):
        await read_json(request)
        return JSONResponse(await run_in_threadpool(self.session.undo))

    async def redo(self, request):
        await read_json(request)
        return JSONResponse(await run_in_threadpool(self.session.redo))

    async def preview(self, request):
        result = await run_in_threadpool(self.session.preview)
        out = {k: v for k, v in result.items() if not isinstance(v, bytes)}
        out.update({k: "data:image/png;base64," + base64.b64encode(v).decode("ascii")
                    for k, v in result.items() if isinstance(v, bytes)})
        return JSONResponse(out)

    async def preview_3d(self, request):
        """The current preview's strands (after computing it) for the page's WebGL view."""
        await run_in_threadpool(self.session.preview)
        data = self.session.preview_3d
        return JSONResponse({"version": data["version"], "per_strand": data["per_strand"],
                             "points": _b64(data["points"]), "colors": _b64(data["colors"])})

    async def head_3d(self, request):
        import numpy as np

        views = self.session.head_views
        return JSONResponse({
            "vertices": _b64(np.ascontiguousarray(views.vertices, np.float32).tobytes()),
            "faces": _b64(np.ascontiguousarray(views.faces, np.uint32).tobytes()),
            "center": [float(c) for c in 0.5 * (views.vertices.min(axis=0)
                                                + views.vertices.max(axis=0))]})

    async def save(self, request):
        path = (await read_json(request)).get("path")
        if path is not None and not isinstance(path, str):
            raise BadRequest(400, "'path' must be a string (relative to the graph's folder)")
        written = await run_in_threadpool(self.session.save, path)
        folder = self.session.parts.folder.resolve()
        return JSONResponse({"saved": str(written.relative_to(folder)),
                             "state": await run_in_threadpool(self.session.state)})

    async def cook_start(self, request):
        await read_json(request)
        return JSONResponse(await run_in_threadpool(self.session.start_cook))

    async def cook_status(self, request):
        cook = self.session.cook
        return JSONResponse({"state": "idle"} if cook is None else cook.status())

    async def cook_picture(self, request):
        name = request.path_params["name"]
        pictures = self.session.cook.pictures if self.session.cook is not None else {}
        if name not in pictures:
            raise BadRequest(404, f"no final {name} picture (cook first)")
        return Response(pictures[name], media_type="image/png",
                        headers={"cache-control": "no-store"})


def create_app(session, allowed_hosts: set[str]) -> SameOrigin:
    """The ASGI application serving ``session`` to requests addressed to ``allowed_hosts``."""
    static = resources.files("hairgraph.editor") / "static"
    e = _Endpoints(session, static)
    api = [("/api/state", e.state, "GET"), ("/api/layer/{name}.png", e.layer, "GET"),
           ("/api/strokes", e.add, "POST"), ("/api/delete", e.delete, "POST"),
           ("/api/pin", e.pin, "POST"), ("/api/undo", e.undo, "POST"),
           ("/api/redo", e.redo, "POST"), ("/api/preview", e.preview, "GET"),
           ("/api/preview3d", e.preview_3d, "GET"), ("/api/head3d", e.head_3d, "GET"),
           ("/api/save", e.save, "POST"), ("/api/cook", e.cook_start, "POST"),
           ("/api/cook", e.cook_status, "GET"), ("/api/cook/{name}.png", e.cook_picture, "GET")]
    routes = [Route("/", e.page)] + [Route(p, _guarded(f), methods=[m]) for p, f, m in api]
    routes.append(Mount("/static", StaticFiles(directory=str(static)), name="static"))
    return SameOrigin(Starlette(routes=routes), allowed_hosts)

"""User strokes: SVG / JSON parsing, validation, preprocessing (ALGORITHMS §3.2) and overlays.

A stroke is an ordered polyline in the photo's pixel coordinates (u right, v down, pixel
centres at integers), drawn root -> tip. SVG user units, after the root ``viewBox`` mapping,
are taken as pixels directly (the half-pixel between SVG's pixel corners and our pixel
centres is ignored: strokes are hand drawn). ``image_size`` is ``(width, height)``.

SVG is parsed by ``defusedxml`` first (entity declarations, external entities and DOCTYPE
internal subsets are refused), then by ``svgelements`` (path data, shapes, transforms,
``viewBox``/``preserveAspectRatio``, units, CSS ``display``). svgelements stops quietly at the
first malformed token, so the path data, point lists, lengths and transforms of the elements
read are checked for syntax first: a malformed file is an error, never half a stroke.

Hostile inputs are bounded by the limits below (a person draws tens of strokes): each is
checked before the work or memory it guards, and exceeding one is a :class:`StrokeError`.
"""

from __future__ import annotations

import io
import json
import re
from typing import Any
from xml.etree.ElementTree import Element, ParseError, TreeBuilder, tostring

import cv2
import numpy as np
import svgelements as se
from defusedxml import DefusedXmlException, DTDForbidden, ExternalReferenceForbidden
from defusedxml.ElementTree import DefusedXMLParser

from ..errors import DataError
from ..image_io import DEFAULT_MAX_PIXELS

#: At most this many strokes in one file.
MAX_STROKES = 10_000
#: At most this many points in all strokes of a file: as read (JSON points, SVG vertices after
#: flattening curves), and again after resampling.
MAX_POINTS = 1_000_000
#: At most this many characters in a strokes file (SVG or JSON).
MAX_TEXT_CHARS = 32 * 2**20
#: At most this many numbers in all path data and point lists of an SVG (svgelements parses
#: them in Python, about 100,000 a second).
MAX_SVG_NUMBERS = 100_000
#: At most this many elements, nested at most this deep, in an SVG.
MAX_SVG_ELEMENTS = 50_000
MAX_SVG_DEPTH = 100
#: A declared image (JSON ``image``) has at most this many pixels: the Photo node's limit.
MAX_IMAGE_PIXELS = DEFAULT_MAX_PIXELS
#: Points may lie at most this many image sizes (max(width, height)) outside the image.
MAX_OUTSIDE_IMAGES = 2
#: Samples per flattened curve segment, at most.
MAX_SAMPLES_PER_SEGMENT = 4096


class StrokeError(DataError):
    """Unusable strokes; the one-line message names the file, the stroke (1-based) and why."""


def _check_text_size(text: str, source: str) -> None:
    if len(text) > MAX_TEXT_CHARS:
        raise StrokeError(f"{source}: file has {len(text):,} characters, over the limit of "
                          f"{MAX_TEXT_CHARS:,} for a strokes file")


# --------------------------------------------------------------------------------------------
# Safe XML
# --------------------------------------------------------------------------------------------


class _SafeParser(DefusedXMLParser):
    """defusedxml's parser (no entity declarations, no external entities), which also refuses
    a DOCTYPE with an internal subset but lets a bare ``<!DOCTYPE svg PUBLIC ...>`` line
    through (as Illustrator writes it; nothing is fetched)."""

    def __init__(self) -> None:
        super().__init__(target=TreeBuilder(), forbid_dtd=True, forbid_entities=True,
                         forbid_external=True)

    def defused_start_doctype_decl(self, name, sysid, pubid, has_internal_subset):
        if has_internal_subset:
            raise DTDForbidden(name, sysid, pubid)


def _parse_xml(text: str, source: str) -> Element:
    parser = _SafeParser()
    try:
        parser.feed(text)
        return parser.close()
    except DTDForbidden:
        raise StrokeError(f"{source}: DOCTYPE internal subsets (DTDs, XML entity declarations) "
                          "are not allowed") from None
    except ExternalReferenceForbidden:
        raise StrokeError(f"{source}: external XML entities are not allowed") from None
    except DefusedXmlException:
        raise StrokeError(f"{source}: XML entity declarations are not allowed") from None
    except ParseError as exc:
        raise StrokeError(f"{source}: not well-formed XML ({exc})") from None


# --------------------------------------------------------------------------------------------
# Syntax checks (svgelements is lenient) and transforms
# --------------------------------------------------------------------------------------------

_NUM = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_LENGTH = re.compile(r"\s*[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\s*"
                     r"(?:px|in|cm|mm|pt|pc|q|em|ex|%)?\s*$", re.IGNORECASE)
_TRANSFORM = re.compile(r"\s*(matrix|translate|scale|rotate|skewX|skewY)\s*\(([^)]*)\)\s*,?")
_TRANSFORM_ARGS = {"matrix": (6,), "translate": (1, 2), "scale": (1, 2), "rotate": (1, 3),
                   "skewX": (1,), "skewY": (1,)}  # fmt: skip
_BLANK = re.compile(r"[\s,]*$")
_ABSOLUTE = re.compile(r"\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(in|cm|mm|pt|pc|q)\s*$",
                       re.IGNORECASE)
_PX_PER_UNIT = {"in": 96.0, "cm": 96.0 / 2.54, "mm": 96.0 / 25.4, "pt": 96.0 / 72.0,
                "pc": 16.0, "q": 96.0 / 101.6}  # fmt: skip
_MOVETO_FIRST = re.compile(r"\s*(?:[Mm]|$)")


def _numbers(text: str, source: str, what: str) -> list[float]:
    """All numbers of a whitespace/comma separated list; anything else is an error."""
    rest = _NUM.sub(" ", text)
    if rest.replace(",", " ").strip():
        raise StrokeError(f"{source}: malformed number list in {what}: {text.strip()[:40]!r}")
    return [float(m) for m in _NUM.findall(text)]


def _check_transform(text: str | None, source: str) -> None:
    """Raise unless ``text`` is a well-formed SVG transform list with the right arity."""
    if not text:
        return
    pos = 0
    while not _BLANK.match(text, pos):
        g = _TRANSFORM.match(text, pos)
        if not g:
            raise StrokeError(f"{source}: malformed transform {text.strip()[:60]!r}")
        name, count = g.group(1), len(_numbers(g.group(2), source, "transform"))
        if count not in _TRANSFORM_ARGS[name]:
            raise StrokeError(f"{source}: {name}() takes {_TRANSFORM_ARGS[name]} numbers in "
                              f"{text.strip()[:60]!r}")
        pos = g.end()


def parse_transform(text: str | None, source: str = "strokes.svg") -> np.ndarray:
    """SVG ``transform`` attribute -> (3, 3) affine, composed left to right (svgelements).

    Supports ``matrix(a b c d e f)``, ``translate(tx [ty])``, ``scale(sx [sy])``,
    ``rotate(deg [cx cy])``, ``skewX(deg)``, ``skewY(deg)``; anything else is an error.
    """
    if not text or not text.strip():
        return np.eye(3)
    _check_transform(text, source)
    m = se.Matrix(text)
    return np.array([[m.a, m.c, m.e], [m.b, m.d, m.f], [0.0, 0.0, 1.0]])


class _SubpathCounter:
    """Receives svgelements' path lexer callbacks: counts the subpaths that draw something
    (what becomes a stroke) and rejects commands with missing numbers."""

    current_point = None  # the lexer reads it for relative coordinates; values do not matter

    def __init__(self) -> None:
        self.count, self._open = 0, False

    def start(self) -> None:
        pass

    def end(self) -> None:
        pass

    def move(self, *args, **kwargs) -> None:
        self._check(args)
        self._open = False

    def closed(self, *args, **kwargs) -> None:
        self._open = False

    def draw(self, *args, **kwargs) -> None:
        self._check(args)
        if not self._open:
            self.count, self._open = self.count + 1, True

    line = quad = cubic = smooth_quad = smooth_cubic = arc = horizontal = vertical = draw

    @staticmethod
    def _check(args) -> None:
        if any(a is None for a in args):
            raise ValueError("missing number")


def _check_path_data(d: str, source: str, what: str) -> int:
    """Check the syntax of path data ``d``; return its number of strokes (drawn subpaths)."""
    if not _MOVETO_FIRST.match(d):
        raise StrokeError(f"{source}: {what}: path data must start with a moveto (M or m)")
    lexer, counter = se.SVGLexicalParser(), _SubpathCounter()
    try:
        lexer.parse(counter, d)
    except (ValueError, TypeError):
        near = d[lexer.pos : lexer.pos + 15]
        raise StrokeError(f"{source}: {what}: malformed path data at char {lexer.pos} "
                          f"near {near!r}") from None
    if not _BLANK.match(d, lexer.pos):
        near = d[lexer.pos : lexer.pos + 15]
        raise StrokeError(f"{source}: {what}: unexpected {near!r} in path data at char "
                          f"{lexer.pos}")
    return counter.count


# --------------------------------------------------------------------------------------------
# SVG documents
# --------------------------------------------------------------------------------------------

_SVG_NS = "http://www.w3.org/2000/svg"
_SKIP = {"defs", "clipPath", "mask", "symbol", "marker", "pattern", "metadata", "title", "desc",
         "style", "script", "text", "foreignObject", "linearGradient", "radialGradient",
         "filter", "image", "use", "switch"}  # fmt: skip


def _local(tag: str) -> str | None:
    """Local name of an SVG (or un-namespaced) element; None for foreign namespaces."""
    if not isinstance(tag, str):  # comments, processing instructions
        return None
    if tag.startswith("{"):
        ns, name = tag[1:].split("}", 1)
        return name if ns == _SVG_NS else None
    return tag


def _hidden(el: Element) -> bool:
    style = el.get("style") or ""
    decl = {k.strip(): v.strip() for k, _, v in (p.partition(":") for p in style.split(";"))}
    return el.get("display") == "none" or decl.get("display") == "none"


def _skipped(el: Element) -> bool:
    name = _local(el.tag)
    return name is None or name in _SKIP or _hidden(el)


class _Checker:
    """One walk over the parsed document: drops what is not drawn as strokes (so svgelements
    never sees it), checks the syntax of what is, and enforces the size limits."""

    def __init__(self, source: str) -> None:
        self.source, self.strokes, self.numbers, self.elements = source, 0, 0, 0

    def walk(self, el: Element, depth: int = 0) -> None:
        self.elements += 1
        if self.elements > MAX_SVG_ELEMENTS or depth > MAX_SVG_DEPTH:
            raise StrokeError(f"{self.source}: more than {MAX_SVG_ELEMENTS:,} elements or "
                              f"nesting deeper than {MAX_SVG_DEPTH}; not a strokes drawing")
        _check_transform(el.get("transform"), self.source)
        self.check(el)
        el[:] = [child for child in el if not _skipped(child)]
        for child in el:
            self.walk(child, depth + 1)

    def what(self, el: Element, name: str) -> str:
        ident = el.get("id")
        label = f"<{name} id={ident!r}>" if ident else f"<{name}>"
        return f"stroke {self.strokes + 1} ({label})"

    def check(self, el: Element) -> None:
        name = _local(el.tag)
        if name == "path":
            d = el.get("d") or ""
            self.count_numbers(d)
            self.strokes += _check_path_data(d, self.source, self.what(el, "path"))
        elif name == "polyline":
            text = el.get("points") or ""
            self.count_numbers(text)
            nums = _numbers(text, self.source, self.what(el, "polyline"))
            if len(nums) % 2:
                raise StrokeError(f"{self.source}: {self.what(el, 'polyline')}: odd number of "
                                  "coordinates")
            self.strokes += bool(nums)
        elif name == "line":
            for key in ("x1", "y1", "x2", "y2"):
                if el.get(key) is not None and not _LENGTH.match(el.get(key)):
                    raise StrokeError(f"{self.source}: {self.what(el, 'line')}: malformed "
                                      f"length {key}={el.get(key)!r}")
            self.strokes += 1
        if self.strokes > MAX_STROKES:
            raise StrokeError(f"{self.source}: more than {MAX_STROKES:,} strokes")

    def count_numbers(self, text: str) -> None:
        self.numbers += len(_NUM.findall(text))
        if self.numbers > MAX_SVG_NUMBERS:
            raise StrokeError(f"{self.source}: path data and point lists hold more than "
                              f"{MAX_SVG_NUMBERS:,} numbers; simplify the strokes")


def _xy(p) -> tuple[float, float]:
    return float(p[0]), float(p[1])


def _cubics(seg) -> list[tuple]:
    """A drawing segment as cubic Bezier control points ``(p0, p1, p2, p3)`` (exact for
    lines and quadratics; arcs in <= 30 degree pieces, by svgelements)."""
    a, b = _xy(seg.start), _xy(seg.end)
    if isinstance(seg, se.CubicBezier):
        return [(a, _xy(seg.control1), _xy(seg.control2), b)]
    if isinstance(seg, se.QuadraticBezier):
        q = _xy(seg.control)
        return [(a, (a[0] + 2 / 3 * (q[0] - a[0]), a[1] + 2 / 3 * (q[1] - a[1])),
                 (b[0] + 2 / 3 * (q[0] - b[0]), b[1] + 2 / 3 * (q[1] - b[1])), b)]
    if isinstance(seg, se.Arc) and seg.rx and seg.ry and a != b:
        try:
            out = [(_xy(c.start), _xy(c.control1), _xy(c.control2), _xy(c.end))
                   for c in seg.as_cubic_curves()]
        except (ValueError, ZeroDivisionError, OverflowError):
            out = []
        if out:
            return out
    # Line, Close, or a degenerate arc: a straight line, as an evenly spaced cubic
    return [(a, ((2 * a[0] + b[0]) / 3, (2 * a[1] + b[1]) / 3),
             ((a[0] + 2 * b[0]) / 3, (a[1] + 2 * b[1]) / 3), b)]


def _shape_subpaths(shape, rows: list, owner: list, first: int) -> int:
    """Append the cubics of each drawn subpath of ``shape`` to ``rows`` (with its stroke index
    in ``owner``, counting from ``first``); return the next stroke index."""
    k, open_ = first, False
    for seg in shape.segments(transformed=True):
        if isinstance(seg, se.Move) or seg.start is None:
            open_ = False
            continue
        if not open_:
            k, open_ = k + 1, True
        cubics = _cubics(seg)
        rows.extend(cubics)
        owner.extend([k - 1] * len(cubics))
        if isinstance(seg, se.Close):
            open_ = False
    return k


def _check_bounds(points: np.ndarray, owner: np.ndarray, size, source: str,
                  what: str = "point") -> None:
    """Refuse finite points more than MAX_OUTSIDE_IMAGES image sizes outside the image."""
    w, h = float(size[0]), float(size[1])
    m = MAX_OUTSIDE_IMAGES * max(w, h)
    with np.errstate(invalid="ignore"):
        out = (points < -m).any(axis=1) | (points[:, 0] > w + m) | (points[:, 1] > h + m)
    if out.any():
        i = int(np.argmax(out))
        x, y = points[i]
        raise StrokeError(
            f"{source}: stroke {int(owner[i]) + 1}: {what} ({x:.6g}, {y:.6g}) is more than "
            f"{MAX_OUTSIDE_IMAGES} image sizes outside the {w:g}x{h:g} image"
        )


def _flatten_cubics(ctrl: np.ndarray, owner: np.ndarray, n_strokes: int, tol: float,
                    source: str) -> list[np.ndarray]:
    """Flatten cubic segments ``ctrl`` (S, 4, 2) px, of strokes ``owner`` (S,) (sorted), into
    one (m, 2) float64 polyline per stroke, all at once.

    Each cubic is sampled uniformly in its parameter with Wang's bound
    n = ceil(sqrt(3 * 2 / 8 * max |P_i - 2 P_{i+1} + P_{i+2}| / tol)) (1 for a straight line),
    which keeps the polyline within ``tol`` px of the curve; the total is checked against
    MAX_POINTS before any sample is made.
    """
    dd = np.linalg.norm(ctrl[:, :-2] - 2 * ctrl[:, 1:-1] + ctrl[:, 2:], axis=2).max(axis=1)
    n = np.clip(np.ceil(np.sqrt(0.75 * dd / tol)), 1, MAX_SAMPLES_PER_SEGMENT).astype(np.int64)
    total = int(n.sum()) + n_strokes
    if total > MAX_POINTS:
        raise StrokeError(f"{source}: flattening the curves to {tol} px takes {total:,} points, "
                          f"over the limit of {MAX_POINTS:,}; simplify the strokes")
    seg = np.repeat(np.arange(len(n)), n)
    t = ((np.arange(seg.size) - np.repeat(np.cumsum(n) - n, n) + 1) / n[seg])[:, None]
    mt = 1.0 - t
    c = ctrl[seg]
    samples = (mt**3 * c[:, 0] + 3 * t * mt**2 * c[:, 1] + 3 * t**2 * mt * c[:, 2]
               + t**3 * c[:, 3])  # fmt: skip
    first_seg = np.searchsorted(owner, np.arange(n_strokes))
    bounds = np.r_[0, np.cumsum(n)][np.r_[first_seg, len(n)]]
    return [_dedupe(np.concatenate([ctrl[first_seg[k], :1], samples[bounds[k] : bounds[k + 1]]]))
            for k in range(n_strokes)]


_PLAIN_LENGTH = re.compile(r"\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(px)?\s*$",
                           re.IGNORECASE)


def svg_image_size(text: str, source: str = "strokes.svg") -> tuple[int, int] | None:
    """The image size an SVG drawn over a photo declares: its root ``width``/``height`` (px,
    or mm/in/pt at 96 dpi), else its ``viewBox`` size; None when it declares neither.

    Returns (width, height) in whole px. Raises StrokeError for unsafe or malformed XML, or
    a size over the Photo node's pixel limit.
    """
    _check_text_size(text, source)
    root = _parse_xml(text, source)
    size = []
    for key in ("width", "height"):
        value = root.get(key) or ""
        plain, absolute = _PLAIN_LENGTH.match(value), _ABSOLUTE.match(value)
        if plain:
            size.append(float(plain.group(1)))
        elif absolute:
            size.append(float(absolute.group(1)) * _PX_PER_UNIT[absolute.group(2).lower()])
    if len(size) != 2:
        box = (root.get("viewBox") or "").replace(",", " ").split()
        try:
            size = [float(box[2]), float(box[3])] if len(box) == 4 else []
        except ValueError:
            size = []
    if len(size) != 2 or not all(np.isfinite(v) and 1 <= v <= MAX_IMAGE_PIXELS for v in size):
        return None
    w, h = int(round(size[0])), int(round(size[1]))
    return _json_image_size({"width": w, "height": h}, source, MAX_IMAGE_PIXELS)


def parse_svg_strokes(
    text: str,
    source: str = "strokes.svg",
    tolerance_px: float = 0.5,
    image_size: Any = None,
) -> list[np.ndarray]:
    """Strokes of an SVG drawn over the photo.

    Every subpath (each moveto, or a drawing command after a closepath) of every ``path``,
    and every ``polyline`` and ``line``, is one stroke, in document order, root -> tip as
    drawn. ``transform`` attributes are composed and the root ``viewBox`` is mapped onto the
    root ``width``/``height`` (CSS px; mm/in/pt at 96 dpi; absent or % -> ``image_size`` if
    given, else the viewBox size). Curves (C/S/Q/T/A) are flattened after transforming, to
    within ``tolerance_px``. Skipped: ``defs``/``clipPath``/``mask``/``symbol``/..., ``text``,
    ``image``, ``use``, foreign-namespace elements (``sodipodi:namedview``...), shapes other
    than path/polyline/line, and anything with ``display: none``.

    Returns
    -------
    list of (m, 2) float64 px.

    Raises
    ------
    StrokeError
        Malformed or unsafe XML (entity declarations, DOCTYPE internal subsets), malformed
        path data / point lists / lengths / transforms, no usable stroke, a point more than
        MAX_OUTSIDE_IMAGES image sizes outside the image (``image_size``, else the SVG's
        viewport), or over a limit (MAX_STROKES, MAX_POINTS, MAX_SVG_NUMBERS, ...).
    """
    _check_text_size(text, source)
    root = _parse_xml(text, source)
    if _local(root.tag) != "svg":
        raise StrokeError(f"{source}: root element is {root.tag!r}, not an SVG <svg>")
    _Checker(source).walk(root)
    for key in ("width", "height"):  # exact px at 96 dpi (svgelements rounds 1/25.4)
        m = _ABSOLUTE.match(root.get(key) or "")
        if m:
            root.set(key, repr(float(m.group(1)) * _PX_PER_UNIT[m.group(2).lower()]))
    width, height = (None, None) if image_size is None else (float(v) for v in image_size)
    try:
        doc = se.SVG.parse(io.StringIO(tostring(root, encoding="unicode")), reify=True,
                           width=width, height=height)
        rows, owner, k = [], [], 0
        for shape in doc.elements():
            if isinstance(shape, (se.Path, se.Polyline, se.SimpleLine)):
                k = _shape_subpaths(shape, rows, owner, k)
    except (ValueError, TypeError, ZeroDivisionError, OverflowError) as exc:
        raise StrokeError(f"{source}: cannot interpret the SVG ({type(exc).__name__}: "
                          f"{' '.join(str(exc).split())[:80]})") from None
    if not rows:
        raise StrokeError(f"{source}: no usable paths (need <path>, <polyline> or <line> strokes)")
    ctrl, owner_ = np.array(rows, dtype=np.float64), np.array(owner, dtype=np.int64)
    flat = ctrl.reshape(-1, 2)
    point_owner = np.repeat(owner_, 4)
    if not np.isfinite(flat).all():
        i = int(np.argmax(~np.isfinite(flat).all(axis=1)))
        raise StrokeError(f"{source}: stroke {int(point_owner[i]) + 1}: NaN or infinite "
                          "coordinate after transforming")
    size = image_size if image_size is not None else (_viewport(doc))
    _check_bounds(ctrl[:, [0, 3]].reshape(-1, 2), np.repeat(owner_, 2), size, source)
    _check_bounds(ctrl[:, 1:3].reshape(-1, 2), np.repeat(owner_, 2), size, source,
                  "curve control point")
    return _flatten_cubics(ctrl, owner_, k, tolerance_px, source)


def _viewport(doc) -> tuple[float, float]:
    """The SVG root's viewport size in px (svgelements resolved width/height)."""
    return float(doc.width), float(doc.height)


def _dedupe(p: np.ndarray) -> np.ndarray:
    """Drop consecutive repeated points."""
    if len(p) < 2:
        return p
    keep = np.r_[True, np.any(np.abs(np.diff(p, axis=0)) > 1e-9, axis=1)]
    return p[keep]


# --------------------------------------------------------------------------------------------
# JSON
# --------------------------------------------------------------------------------------------


def _json_image_size(img: Any, source: str, max_pixels: int) -> tuple[int, int] | None:
    if img is None:
        return None
    try:
        size = (int(img["width"]), int(img["height"]))
        ok = size[0] == img["width"] and size[1] == img["height"] and min(size) > 0
    except (KeyError, TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise StrokeError(f"{source}: 'image' must be {{'width': int > 0, 'height': int > 0}}")
    if size[0] * size[1] > max_pixels:
        raise StrokeError(f"{source}: image: {size[0]}x{size[1]} = {size[0] * size[1]:,} pixels "
                          f"is over the limit of {max_pixels:,}")
    return size


def _json_points(item: Any, k: int, source: str) -> np.ndarray:
    pts = item.get("points") if isinstance(item, dict) else item
    try:
        arr = np.array(pts, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        arr = None
    if arr is None or arr.ndim != 2 or arr.shape[1] != 2:
        raise StrokeError(f"{source}: stroke {k}: 'points' must be a list of [u, v] pairs")
    return arr


def parse_json_strokes(
    text: str, source: str = "strokes.json", max_pixels: int = MAX_IMAGE_PIXELS
) -> tuple[list[np.ndarray], tuple[int, int] | None]:
    """Strokes of DESIGN §5's JSON: ``{"image": {"width", "height"}, "strokes": [{"points":
    [[u, v], ...]}, ...]}`` ("image" optional; a stroke may also be a bare list of points).

    At most MAX_STROKES strokes and MAX_POINTS points; the declared image at most
    ``max_pixels`` pixels (the Photo node's limit); with a declared image, no point more than
    MAX_OUTSIDE_IMAGES image sizes outside it.

    Returns
    -------
    strokes : list of (m, 2) float64 px.
    image_size : (width, height) or None.
    """
    _check_text_size(text, source)
    arrays = text.count("[")  # every point is a JSON array: a cheap bound before parsing
    if arrays > MAX_POINTS + MAX_STROKES + 1:
        raise StrokeError(f"{source}: {arrays:,} JSON arrays: over the limits of {MAX_POINTS:,} "
                          f"points and {MAX_STROKES:,} strokes")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise StrokeError(f"{source}: invalid JSON ({exc.msg} at line {exc.lineno})") from None
    except RecursionError:
        raise StrokeError(f"{source}: invalid JSON (nested too deeply)") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("strokes"), list):
        raise StrokeError(f"{source}: expected an object with a 'strokes' list")
    size = _json_image_size(doc.get("image"), source, max_pixels)
    items = doc["strokes"]
    if len(items) > MAX_STROKES:
        raise StrokeError(f"{source}: strokes: {len(items):,} strokes, over the limit of "
                          f"{MAX_STROKES:,}")
    strokes, total = [], 0
    for k, item in enumerate(items, start=1):
        strokes.append(_json_points(item, k, source))
        total += len(strokes[-1])
        if total > MAX_POINTS:
            raise StrokeError(f"{source}: stroke {k}: more than {MAX_POINTS:,} points in "
                              "all strokes so far (the limit)")
    if not strokes:
        raise StrokeError(f"{source}: the 'strokes' list is empty")
    if size is not None:
        points, owner, _ = _concat(strokes)
        _check_bounds(points, owner, size, source)
    return strokes, size


# --------------------------------------------------------------------------------------------
# Validation and preprocessing
# --------------------------------------------------------------------------------------------


def _concat(strokes: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All points (P, 2) float64, each point's stroke (P,) and each stroke's first index (K,)."""
    lengths = np.array([len(s) for s in strokes], dtype=np.int64)
    points = np.concatenate(strokes).astype(np.float64, copy=False) if len(strokes) else (
        np.zeros((0, 2)))
    starts = np.cumsum(lengths) - lengths
    return points, np.repeat(np.arange(len(strokes)), lengths), starts


def _segments_hit_rect(a: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """Per segment a -> a + d (S, 2): does it touch the box [lo, hi]? (Liang-Barsky)."""
    pp = np.concatenate([-d, d], axis=1)  # (S, 4): -dx, -dy, dx, dy
    qq = np.concatenate([a - lo, hi - a], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = qq / pp
    t0 = np.max(np.where(pp < 0, r, 0.0), axis=1)
    t1 = np.min(np.where(pp > 0, r, 1.0), axis=1)
    parallel_out = np.any((pp == 0) & (qq < 0), axis=1)
    return (t0 <= t1) & ~parallel_out


def _as_point_arrays(strokes: Any, source: str) -> list[np.ndarray]:
    if strokes is None or len(strokes) == 0:
        raise StrokeError(f"{source}: no strokes")
    if len(strokes) > MAX_STROKES:
        raise StrokeError(f"{source}: {len(strokes):,} strokes, over the limit of {MAX_STROKES:,}")
    arrays = []
    for k, s in enumerate(strokes, start=1):
        p = np.asarray(s, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2 or len(p) == 0:
            raise StrokeError(f"{source}: stroke {k}: points must be (m, 2), got shape {p.shape}")
        arrays.append(p)
    total = sum(len(p) for p in arrays)
    if total > MAX_POINTS:
        raise StrokeError(f"{source}: {total:,} points in all strokes, over the limit of "
                          f"{MAX_POINTS:,}")
    return arrays


def validate_strokes(strokes: Any, image_size: Any, source: str = "strokes") -> list[str]:
    """Check strokes; raise on unusable ones, return warnings for suspicious ones.

    Errors (:class:`StrokeError`, one line with ``source`` and the 1-based stroke number):
    no strokes; not an (m, 2) array; NaN/inf; fewer than 2 distinct points; over MAX_STROKES
    strokes or MAX_POINTS points; a point more than MAX_OUTSIDE_IMAGES image sizes outside the
    image; entirely outside the image (no segment touches [-0.5, W - 0.5] x [-0.5, H - 0.5]).
    Warnings: a stroke partly outside the image (kept as drawn, §3.2). ``image_size=None``
    skips the bounds tests. All checks are vectorised over every point of every stroke.
    """
    points, owner, starts = _concat(_as_point_arrays(strokes, source))
    finite = np.isfinite(points).all(axis=1)
    if not finite.all():
        k = int(owner[np.argmin(finite)]) + 1
        raise StrokeError(f"{source}: stroke {k}: contains NaN or infinite coordinates")
    moves = np.logical_or.reduceat(np.any(points != points[starts][owner], axis=1), starts)
    if not moves.all():
        raise StrokeError(f"{source}: stroke {int(np.argmin(moves)) + 1}: fewer than 2 distinct "
                          "points")
    if image_size is None:
        return []
    w, h = image_size
    _check_bounds(points, owner, image_size, source)
    lo, hi = np.array([-0.5, -0.5]), np.array([w - 0.5, h - 0.5])
    inside = np.all((points >= lo) & (points <= hi), axis=1)
    n_inside = np.add.reduceat(inside.astype(np.int64), starts)
    hit = np.r_[_segments_hit_rect(points[:-1], np.diff(points, axis=0), lo, hi), False]
    hit &= np.r_[owner[1:] == owner[:-1], False]
    touches = np.logical_or.reduceat(hit, starts) | (n_inside > 0)
    if not touches.all():
        k = int(np.argmin(touches)) + 1
        raise StrokeError(f"{source}: stroke {k}: lies entirely outside the {w}x{h} image")
    lengths = np.diff(np.r_[starts, len(points)])
    return [f"{source}: stroke {k + 1}: {int(lengths[k] - n_inside[k])} of {int(lengths[k])} "
            f"points outside the {w}x{h} image (kept as drawn)"
            for k in np.flatnonzero(n_inside < lengths)]


def smooth_stroke(points: Any) -> np.ndarray:
    """3-point moving average of the interior points; endpoints kept. (m, 2) -> (m, 2) float64."""
    p = np.asarray(points, dtype=np.float64)
    out = p.copy()
    if len(p) > 2:
        out[1:-1] = (p[:-2] + p[1:-1] + p[2:]) / 3.0
    return out


def resample_stroke(points: Any, spacing_px: float = 5.0, num_points: int | None = None):
    """Uniform arc-length resampling of an (m, 2) polyline, endpoints kept.

    ``num_points`` points if given, else ``round(length / spacing_px) + 1`` (at least 2).
    Returns (k, 2) float32.
    """
    p = _dedupe(np.asarray(points, dtype=np.float64))
    if len(p) < 2:
        raise StrokeError("stroke has fewer than 2 distinct points")
    cum = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]
    if num_points is None:
        if not spacing_px > 0:
            raise ValueError(f"spacing_px must be positive, got {spacing_px}")
        num_points = max(2, int(round(cum[-1] / spacing_px)) + 1)
    if num_points < 2:
        raise ValueError(f"num_points must be >= 2, got {num_points}")
    if num_points > MAX_POINTS:
        raise StrokeError(f"resampling the stroke gives {num_points:,} points, over the limit "
                          f"of {MAX_POINTS:,}")
    s = np.linspace(0.0, cum[-1], num_points)
    out = np.stack([np.interp(s, cum, p[:, 0]), np.interp(s, cum, p[:, 1])], axis=1)
    out[-1] = p[-1]
    return out.astype(np.float32)


def prepare_stroke(points: Any, spacing_px: float = 5.0, num_points: int | None = None):
    """ALGORITHMS §3.2: 3-point moving average (endpoints kept), then uniform arc-length
    resampling (``spacing_px``, or exactly ``num_points``). (m, 2) px -> (k, 2) float32 px."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or not np.all(np.isfinite(p)):
        raise StrokeError(f"stroke must be a finite (m, 2) array, got shape {p.shape}")
    return resample_stroke(smooth_stroke(_dedupe(p)), spacing_px, num_points)


def _dedupe_all(points: np.ndarray, owner: np.ndarray):
    """:func:`_dedupe` of every stroke of a concatenation at once."""
    keep = np.r_[True, np.any(np.abs(np.diff(points, axis=0)) > 1e-9, axis=1)]
    keep |= np.r_[True, owner[1:] != owner[:-1]]
    return points[keep], owner[keep]


def _starts_ends(owner: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    counts = np.bincount(owner, minlength=n)
    ends = np.cumsum(counts) - 1
    return ends - counts + 1, ends


def prepare_strokes(strokes: Any, spacing_px: float = 5.0, source: str = "strokes"):
    """:func:`prepare_stroke` of every stroke, vectorised over all of them (one numpy pass,
    not one per stroke), with the resampled total checked against MAX_POINTS first.

    Parameters
    ----------
    strokes : sequence of (m, 2) px, finite, each with >= 2 distinct points.

    Returns
    -------
    list of (k, 2) float32 px, the same as ``[prepare_stroke(s, spacing_px) for s in strokes]``.
    """
    if not spacing_px > 0:
        raise ValueError(f"spacing_px must be positive, got {spacing_px}")
    arrays = _as_point_arrays(strokes, source)
    n = len(arrays)
    p, owner, _ = _concat(arrays)
    if not np.isfinite(p).all():
        raise StrokeError(f"{source}: stroke {int(owner[np.argmin(np.isfinite(p).all(1))]) + 1}: "
                          "contains NaN or infinite coordinates")
    p, owner = _dedupe_all(p, owner)
    first, last = _starts_ends(owner, n)
    interior = np.ones(len(p), dtype=bool)
    interior[first], interior[last] = False, False
    smooth = p.copy()
    idx = np.flatnonzero(interior)
    smooth[idx] = (p[idx - 1] + p[idx] + p[idx + 1]) / 3.0
    p, owner = _dedupe_all(smooth, owner)
    first, last = _starts_ends(owner, n)
    if np.any(last == first):
        k = int(np.argmax(last == first)) + 1
        raise StrokeError(f"{source}: stroke {k}: fewer than 2 distinct points")
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    seg[owner[1:] != owner[:-1]] = 0.0
    cum = np.r_[0.0, np.cumsum(seg)]
    length = cum[last] - cum[first]
    count = np.maximum(2, np.round(length / spacing_px).astype(np.int64) + 1)
    if int(count.sum()) > MAX_POINTS:
        raise StrokeError(
            f"{source}: resampling {float(length.sum()):,.0f} px of strokes every {spacing_px} px "
            f"gives {int(count.sum()):,} points, over the limit of {MAX_POINTS:,}"
        )
    k = np.repeat(np.arange(n), count)
    j = np.arange(k.size) - np.repeat(np.cumsum(count) - count, count)
    s = cum[first][k] + length[k] * (j / (count[k] - 1))
    i = np.clip(np.searchsorted(cum, s, side="right") - 1, first[k], last[k] - 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip(np.nan_to_num((s - cum[i]) / seg[i]), 0.0, 1.0)[:, None]
    out = p[i] + t * (p[i + 1] - p[i])
    out[np.cumsum(count) - 1] = p[last]
    return np.split(out.astype(np.float32), np.cumsum(count)[:-1])


# --------------------------------------------------------------------------------------------
# Overlay
# --------------------------------------------------------------------------------------------


def _palette(n: int) -> list[tuple[int, int, int]]:
    hsv = np.zeros((1, max(n, 1), 3), np.uint8)
    hsv[0, :, 0] = (np.arange(max(n, 1)) * 180 // max(n, 1) + 15) % 180
    hsv[0, :, 1:] = 255
    return [tuple(px) for px in cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0].tolist()]


#: Strokes beyond this many are drawn without their number (it would be clutter).
MAX_LABELS = 100
#: Above this many points in all strokes, lines are drawn 1 px thick (anti-aliased thick
#: lines cost ~8x more to rasterise).
THIN_LINES_ABOVE = 100_000


def _arrow_barbs(p: np.ndarray, owner: np.ndarray, first: np.ndarray, last: np.ndarray,
                 arrow_px: float) -> np.ndarray:
    """The two barbs of each stroke's arrow head, as cv2.arrowedLine draws them from the point
    ``arrow_px`` back along the stroke (at most half its length) to the tip: (K, 3, 2) float64
    polylines barb -> tip -> barb."""
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    seg[owner[1:] != owner[:-1]] = 0.0
    cum = np.r_[0.0, np.cumsum(seg)]
    back_s = cum[last] - np.minimum(arrow_px, 0.5 * (cum[last] - cum[first]))
    i = np.clip(np.searchsorted(cum, back_s, side="right") - 1, first, np.maximum(last - 1, first))
    j = np.minimum(i + 1, len(p) - 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip(np.nan_to_num((back_s - cum[i]) / seg[np.minimum(i, len(seg) - 1)]), 0, 1)
    tip = p[last]
    back = np.where((last > first)[:, None], p[i] + t[:, None] * (p[j] - p[i]), tip)
    size = np.linalg.norm(back - tip, axis=1)  # cv2's tipLength=1.0
    angle = np.arctan2(back[:, 1] - tip[:, 1], back[:, 0] - tip[:, 0])
    barb = [tip + size[:, None] * np.stack([np.cos(angle + d), np.sin(angle + d)], axis=1)
            for d in (np.pi / 4, -np.pi / 4)]
    return np.stack([barb[0], tip, barb[1]], axis=1)


def _draw_labels(out: np.ndarray, roots: np.ndarray, colors, thickness: int) -> None:
    for k, (root, color) in enumerate(zip(np.round(roots).astype(int).tolist(), colors,
                                          strict=False), start=1):
        root = tuple(root)
        cv2.circle(out, root, thickness + 1, color, -1, cv2.LINE_AA)
        if k > MAX_LABELS:
            continue
        org = (root[0] + 5, root[1] - 5)
        cv2.putText(out, str(k), org, cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(out, str(k), org, cv2.FONT_HERSHEY_SIMPLEX, 0.5, color, 1, cv2.LINE_AA)


def strokes_overlay(
    image: np.ndarray, strokes: Any, thickness: int = 2, arrow_px: float = 12.0
) -> np.ndarray:
    """Draw strokes on a copy of ``image``: polyline, arrow head at the tip, number at the root.

    One ``cv2.polylines`` call per colour, so the cost is the pixels drawn, not the strokes:
    numbers only on the first MAX_LABELS strokes, 1 px lines above THIN_LINES_ABOVE points.

    Parameters
    ----------
    image : (H, W, 3) uint8 (or (H, W), converted to 3 channels).
    strokes : sequence of (m, 2) px, root first.

    Returns
    -------
    (H, W, 3) uint8.
    """
    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim not in (2, 3):
        raise ValueError(f"image must be (H, W, 3) uint8, got {img.shape} {img.dtype}")
    out = np.ascontiguousarray(np.dstack([img] * 3) if img.ndim == 2 else img.copy())
    if len(strokes) == 0:
        return out
    shift = 4
    p, owner, _ = _concat([np.asarray(s, dtype=np.float64).reshape(-1, 2) for s in strokes])
    p, owner = _dedupe_all(p, owner)
    first, last = _starts_ends(owner, len(strokes))
    fix = np.round(p * (1 << shift)).astype(np.int32)
    barbs = np.round(_arrow_barbs(p, owner, first, last, arrow_px) * (1 << shift)).astype(np.int32)
    colors = _palette(len(strokes))
    by_color: dict[tuple, list] = {}
    for k, poly in enumerate(np.split(fix, first[1:])):
        by_color.setdefault(colors[k], []).append(poly)
        if last[k] > first[k]:
            by_color[colors[k]].append(barbs[k])
    line = thickness if len(p) <= THIN_LINES_ABOVE else 1
    for color, polys in by_color.items():
        cv2.polylines(out, polys, False, color, line, cv2.LINE_AA, shift)
    _draw_labels(out, p[first], colors, thickness)
    return out


def strokes_to_svg(strokes: Any, image_size: Any) -> str:
    """An SVG document with one ``path`` per stroke (root first), in pixel coordinates, that
    :func:`parse_svg_strokes` reads back and a vector editor can open over the photo."""
    width, height = (int(v) for v in image_size)
    paths = []
    for i, stroke in enumerate(strokes, 1):
        pts = np.asarray(stroke, dtype=np.float64)
        d = "M " + " L ".join(f"{u:.2f} {v:.2f}" for u, v in pts)
        paths.append(f'  <path id="stroke{i}" d="{d}" fill="none" stroke="#ff4000" '
                     f'stroke-width="2"/>')
    return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
            f'viewBox="0 0 {width} {height}">\n' + "\n".join(paths) + "\n</svg>\n")

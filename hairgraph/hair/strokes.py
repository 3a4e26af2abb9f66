"""User strokes: SVG / JSON parsing, validation, preprocessing (ALGORITHMS §3.2) and overlays.

A stroke is an ordered polyline in the photo's pixel coordinates (u right, v down, pixel
centres at integers), drawn root -> tip. SVG user units, after the root ``viewBox`` mapping,
are taken as pixels directly (the half-pixel between SVG's pixel corners and our pixel
centres is ignored: strokes are hand drawn). ``image_size`` is ``(width, height)``.
"""

from __future__ import annotations

import json
import math
import re
import xml.parsers.expat as expat
from typing import Any
from xml.etree.ElementTree import Element, TreeBuilder

import cv2
import numpy as np

from ..errors import DataError


class StrokeError(DataError):
    """Unusable strokes; the one-line message names the file, the stroke (1-based) and why."""


# --------------------------------------------------------------------------------------------
# Safe XML
# --------------------------------------------------------------------------------------------


def _qname(name: str) -> str:
    return "{" + name if "}" in name else name


def _parse_xml(text: str, source: str) -> Element:
    """Parse XML with expat, refusing what defusedxml refuses by default: entity declarations
    (billion laughs, quadratic blow-up), external entities and DTD internal subsets. A bare
    ``<!DOCTYPE svg PUBLIC ...>`` line (no internal subset) is allowed: nothing is fetched."""
    builder = TreeBuilder()
    parser = expat.ParserCreate(namespace_separator="}")

    def start(tag, attrs):
        builder.start(_qname(tag), {_qname(k): v for k, v in attrs.items()})

    def doctype(name, sysid, pubid, has_internal_subset):
        if has_internal_subset:
            raise StrokeError(f"{source}: DOCTYPE internal subsets (entities) are not allowed")

    def entity(name, *args):
        raise StrokeError(f"{source}: XML entity declarations are not allowed (entity {name!r})")

    def external(*args):
        raise StrokeError(f"{source}: external XML entities are not allowed")

    parser.StartElementHandler = start
    parser.EndElementHandler = lambda tag: builder.end(_qname(tag))
    parser.StartDoctypeDeclHandler = doctype
    parser.EntityDeclHandler = entity
    parser.UnparsedEntityDeclHandler = entity
    parser.ExternalEntityRefHandler = external
    try:
        parser.Parse(text, True)
    except expat.ExpatError as exc:
        raise StrokeError(f"{source}: not well-formed XML ({exc})") from exc
    return builder.close()


# --------------------------------------------------------------------------------------------
# Numbers, lengths, transforms
# --------------------------------------------------------------------------------------------

_NUM = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_LENGTH = re.compile(r"\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*([a-zA-Z%]*)\s*$")
_PX_PER_UNIT = {"": 1.0, "px": 1.0, "in": 96.0, "cm": 96.0 / 2.54, "mm": 96.0 / 25.4,
                "pt": 96.0 / 72.0, "pc": 16.0, "q": 96.0 / 101.6}  # fmt: skip
_TRANSFORM = re.compile(r"\s*(matrix|translate|scale|rotate|skewX|skewY)\s*\(([^)]*)\)\s*,?")


def _numbers(text: str, source: str, what: str) -> list[float]:
    """All numbers of a whitespace/comma separated list; anything else is an error."""
    rest = _NUM.sub(" ", text)
    if rest.replace(",", " ").strip():
        raise StrokeError(f"{source}: malformed number list in {what}: {text.strip()[:40]!r}")
    return [float(m) for m in _NUM.findall(text)]


def _length(text: str | None, source: str, what: str) -> float | None:
    """An SVG length in CSS px (absolute units at 96 dpi); None for absent or relative (%)."""
    if text is None:
        return None
    m = _LENGTH.match(text)
    if not m:
        raise StrokeError(f"{source}: malformed length in {what}: {text!r}")
    unit = m.group(2).lower()
    if unit in ("%", "em", "ex"):
        return None
    if unit not in _PX_PER_UNIT:
        raise StrokeError(f"{source}: unknown unit {unit!r} in {what}")
    return float(m.group(1)) * _PX_PER_UNIT[unit]


def _affine(a, b, c, d, e, f) -> np.ndarray:
    return np.array([[a, c, e], [b, d, f], [0.0, 0.0, 1.0]])


def parse_transform(text: str | None, source: str = "strokes.svg") -> np.ndarray:
    """SVG ``transform`` attribute -> (3, 3) affine, composed left to right.

    Supports ``matrix(a b c d e f)``, ``translate(tx [ty])``, ``scale(sx [sy])``,
    ``rotate(deg [cx cy])``, ``skewX(deg)``, ``skewY(deg)``.
    """
    m = np.eye(3)
    if not text or not text.strip():
        return m
    pos = 0
    while pos < len(text) and text[pos:].strip():
        g = _TRANSFORM.match(text, pos)
        if not g:
            raise StrokeError(f"{source}: malformed transform {text.strip()[:60]!r}")
        name, args = g.group(1), _numbers(g.group(2), source, "transform")
        m = m @ _one_transform(name, args, source, text)
        pos = g.end()
    return m


def _one_transform(name: str, a: list[float], source: str, text: str) -> np.ndarray:
    counts = {"matrix": (6,), "translate": (1, 2), "scale": (1, 2), "rotate": (1, 3),
              "skewX": (1,), "skewY": (1,)}  # fmt: skip
    if len(a) not in counts[name]:
        raise StrokeError(f"{source}: {name}() takes {counts[name]} numbers in {text.strip()!r}")
    if name == "matrix":
        return _affine(*a)
    if name == "translate":
        return _affine(1, 0, 0, 1, a[0], a[1] if len(a) == 2 else 0.0)
    if name == "scale":
        return _affine(a[0], 0, 0, a[1] if len(a) == 2 else a[0], 0, 0)
    if name == "rotate":
        c, s = math.cos(math.radians(a[0])), math.sin(math.radians(a[0]))
        r = _affine(c, s, -s, c, 0, 0)
        if len(a) == 3:
            return _affine(1, 0, 0, 1, a[1], a[2]) @ r @ _affine(1, 0, 0, 1, -a[1], -a[2])
        return r
    if name == "skewX":
        return _affine(1, 0, math.tan(math.radians(a[0])), 1, 0, 0)
    return _affine(1, math.tan(math.radians(a[0])), 0, 1, 0, 0)


def _viewbox_transform(root: Element, source: str, image_size) -> np.ndarray:
    """Root viewBox -> viewport (px) mapping with ``preserveAspectRatio``."""
    vb = root.get("viewBox")
    if vb is None:
        return np.eye(3)
    nums = _numbers(vb, source, "viewBox")
    if len(nums) != 4 or nums[2] <= 0 or nums[3] <= 0:
        raise StrokeError(f"{source}: viewBox must be 'min-x min-y width height', size > 0")
    x0, y0, vw, vh = nums
    width = _length(root.get("width"), source, "svg width")
    height = _length(root.get("height"), source, "svg height")
    if width is None or height is None:
        if image_size is not None:
            width, height = float(image_size[0]), float(image_size[1])
        else:  # no viewport size: the viewBox itself is the canvas in px
            width, height = (width or vw), (height or vh)
    sx, sy = width / vw, height / vh
    par = (root.get("preserveAspectRatio") or "xMidYMid meet").replace("defer", "").split()
    align = par[0] if par else "xMidYMid"
    if align != "none":
        s = max(sx, sy) if (len(par) > 1 and par[1] == "slice") else min(sx, sy)
        fx = {"xMin": 0.0, "xMid": 0.5, "xMax": 1.0}.get(align[:4], 0.5)
        fy = {"YMin": 0.0, "YMid": 0.5, "YMax": 1.0}.get(align[4:], 0.5)
        tx, ty = fx * (width - vw * s), fy * (height - vh * s)
        return _affine(s, 0, 0, s, tx - x0 * s, ty - y0 * s)
    return _affine(sx, 0, 0, sy, -x0 * sx, -y0 * sy)


# --------------------------------------------------------------------------------------------
# Path data
# --------------------------------------------------------------------------------------------

_COMMANDS = set("MmLlHhVvCcSsQqTtAaZz")
_ARGS = {"M": 2, "L": 2, "H": 1, "V": 1, "C": 6, "S": 4, "Q": 4, "T": 2, "A": 7}


class _Scanner:
    """Character scanner for SVG path data (handles '-.5.5', '1e-3', compact arc flags)."""

    def __init__(self, text: str, source: str, what: str):
        self.s, self.i, self.source, self.what = text, 0, source, what

    def error(self, msg: str) -> StrokeError:
        near = self.s[self.i : self.i + 15]
        return StrokeError(f"{self.source}: {self.what}: {msg} at char {self.i} near {near!r}")

    def skip(self, comma: bool = True) -> None:
        s, n = self.s, len(self.s)
        while self.i < n and s[self.i] in " \t\r\n":
            self.i += 1
        if comma and self.i < n and s[self.i] == ",":
            self.i += 1
            self.skip(comma=False)

    def at_end(self) -> bool:
        self.skip(comma=False)
        return self.i >= len(self.s)

    def number(self) -> float:
        self.skip()
        m = _NUM.match(self.s, self.i)
        if not m:
            raise self.error("expected a number")
        self.i = m.end()
        return float(m.group())

    def flag(self) -> float:
        self.skip()
        if self.i < len(self.s) and self.s[self.i] in "01":
            self.i += 1
            return float(self.s[self.i - 1])
        raise self.error("expected an arc flag 0 or 1")

    def args(self, cmd: str) -> list[float]:
        if cmd in "Aa":
            return [self.number(), self.number(), self.number(), self.flag(), self.flag(),
                    self.number(), self.number()]  # fmt: skip
        return [self.number() for _ in range(_ARGS[cmd.upper()])]


def _arc_to_cubics(p0, rx, ry, phi_deg, large, sweep, p1) -> list[np.ndarray]:
    """SVG elliptical arc (implementation notes F.6.5) as cubic Beziers of <= 90 degrees."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    if np.allclose(p0, p1):
        return []
    rx, ry = abs(rx), abs(ry)
    if rx == 0 or ry == 0:
        return [np.array([p0, p1])]
    phi = math.radians(phi_deg)
    rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
    x1, y1 = rot.T @ ((p0 - p1) / 2.0)
    lam = x1 * x1 / (rx * rx) + y1 * y1 / (ry * ry)
    if lam > 1:
        rx, ry = rx * math.sqrt(lam), ry * math.sqrt(lam)
    num = rx * rx * ry * ry - rx * rx * y1 * y1 - ry * ry * x1 * x1
    den = rx * rx * y1 * y1 + ry * ry * x1 * x1
    coef = math.sqrt(max(0.0, num / den)) * (-1.0 if large == sweep else 1.0)
    cxp, cyp = coef * rx * y1 / ry, -coef * ry * x1 / rx
    center = rot @ np.array([cxp, cyp]) + (p0 + p1) / 2.0
    th1 = math.atan2((y1 - cyp) / ry, (x1 - cxp) / rx)
    th2 = math.atan2((-y1 - cyp) / ry, (-x1 - cxp) / rx)
    dth = th2 - th1
    if sweep and dth < 0:
        dth += 2 * math.pi
    elif not sweep and dth > 0:
        dth -= 2 * math.pi
    n = max(1, math.ceil(abs(dth) / (math.pi / 2) - 1e-9))
    step = dth / n
    k = 4.0 / 3.0 * math.tan(step / 4.0)
    to_user = rot @ np.diag([rx, ry])
    out = []
    for j in range(n):
        a, b = th1 + j * step, th1 + (j + 1) * step
        ea, eb = np.array([math.cos(a), math.sin(a)]), np.array([math.cos(b), math.sin(b)])
        da, db = np.array([-ea[1], ea[0]]), np.array([-eb[1], eb[0]])
        unit = np.array([ea, ea + k * da, eb - k * db, eb])
        out.append(unit @ to_user.T + center)
    out[0][0], out[-1][-1] = p0, p1
    return out


def parse_path_data(d: str, source: str = "strokes.svg", what: str = "path") -> list[list]:
    """SVG path ``d`` -> subpaths, each a list of Bezier segments in user units.

    Each segment is a (k + 1, 2) float64 array of control points (k = 1 line, 2 quadratic,
    3 cubic) starting at the current point. Arcs become cubics. Subpaths with no drawing
    command (a lone moveto) are dropped.
    """
    sc = _Scanner(d, source, what)
    subpaths: list[list] = []
    current: list | None = None
    cur = np.zeros(2)
    start = np.zeros(2)
    prev_cmd, prev_ctrl = "", cur
    cmd = ""
    started = False
    while not sc.at_end():
        c = sc.s[sc.i]
        if c in _COMMANDS:
            cmd = c
            sc.i += 1
        elif c.isalpha():
            raise sc.error(f"unknown path command {c!r}")
        elif not cmd or cmd in "Zz":
            raise sc.error("numbers without a path command")
        elif cmd == "M":
            cmd = "L"
        elif cmd == "m":
            cmd = "l"
        if not started and cmd not in "Mm":
            raise sc.error("path data must start with a moveto (M or m)")
        started = True
        up, rel = cmd.upper(), cmd.islower()
        if up == "Z":
            if current is not None:
                current.append(np.array([cur, start]))
                subpaths.append(current)
                current = None
            cur = start.copy()
            prev_cmd = "Z"
            continue
        a = sc.args(cmd)
        base = cur if rel else np.zeros(2)
        if up == "M":
            if current:
                subpaths.append(current)
            current = None
            cur = base + a[:2]
            start = cur.copy()
            prev_cmd = "M"
            continue
        if current is None:
            current = []
        if up == "L":
            seg = np.array([cur, base + a[:2]])
        elif up == "H":
            seg = np.array([cur, [a[0] + (cur[0] if rel else 0.0), cur[1]]])
        elif up == "V":
            seg = np.array([cur, [cur[0], a[0] + (cur[1] if rel else 0.0)]])
        elif up == "C":
            seg = np.array([cur, base + a[0:2], base + a[2:4], base + a[4:6]])
        elif up == "S":
            c1 = 2 * cur - prev_ctrl if prev_cmd in "CS" else cur
            seg = np.array([cur, c1, base + a[0:2], base + a[2:4]])
        elif up == "Q":
            seg = np.array([cur, base + a[0:2], base + a[2:4]])
        elif up == "T":
            c1 = 2 * cur - prev_ctrl if prev_cmd in "QT" else cur
            seg = np.array([cur, c1, base + a[0:2]])
        else:  # A
            arcs = _arc_to_cubics(cur, a[0], a[1], a[2], a[3], a[4], base + a[5:7])
            current.extend(arcs)
            cur = base + a[5:7]
            prev_cmd = "A"
            continue
        current.append(seg)
        prev_ctrl = seg[-2]
        cur = seg[-1].copy()
        prev_cmd = up
    if current:
        subpaths.append(current)
    return subpaths


def _flatten(segments: list[np.ndarray], tol: float) -> np.ndarray:
    """Flatten Bezier segments (already in px) into an (m, 2) polyline.

    Each curve is sampled uniformly in its parameter with Wang's bound
    n = ceil(sqrt(k (k - 1) / 8 * max |P_i - 2 P_{i+1} + P_{i+2}| / tol)), which keeps the
    polyline within ``tol`` px of the curve.
    """
    pts = [segments[0][:1]]
    for seg in segments:
        k = len(seg) - 1
        if k == 1:
            pts.append(seg[1:])
            continue
        dd = np.linalg.norm(seg[:-2] - 2 * seg[1:-1] + seg[2:], axis=1).max()
        n = int(min(4096, max(1, math.ceil(math.sqrt(k * (k - 1) / 8.0 * dd / tol)))))
        t = np.linspace(0.0, 1.0, n + 1)[1:, None]
        if k == 2:
            b = [(1 - t) ** 2, 2 * t * (1 - t), t**2]
        else:
            b = [(1 - t) ** 3, 3 * t * (1 - t) ** 2, 3 * t**2 * (1 - t), t**3]
        pts.append(sum(w * p for w, p in zip(b, seg, strict=True)))
    return _dedupe(np.concatenate(pts))


def _dedupe(p: np.ndarray) -> np.ndarray:
    """Drop consecutive repeated points."""
    if len(p) < 2:
        return p
    keep = np.r_[True, np.any(np.abs(np.diff(p, axis=0)) > 1e-9, axis=1)]
    return p[keep]


# --------------------------------------------------------------------------------------------
# SVG documents
# --------------------------------------------------------------------------------------------

_SVG_NS = "http://www.w3.org/2000/svg"
_SKIP = {"defs", "clipPath", "mask", "symbol", "marker", "pattern", "metadata", "title", "desc",
         "style", "script", "text", "foreignObject", "linearGradient", "radialGradient",
         "filter", "image", "use", "switch"}  # fmt: skip


def _local(tag: str) -> str | None:
    """Local name of an SVG (or un-namespaced) element; None for foreign namespaces."""
    if tag.startswith("{"):
        ns, name = tag[1:].split("}", 1)
        return name if ns == _SVG_NS else None
    return tag


def _hidden(el: Element) -> bool:
    style = el.get("style") or ""
    decl = {k.strip(): v.strip() for k, _, v in (p.partition(":") for p in style.split(";"))}
    return el.get("display") == "none" or decl.get("display") == "none"


def parse_svg_strokes(
    text: str,
    source: str = "strokes.svg",
    tolerance_px: float = 0.5,
    image_size: Any = None,
) -> list[np.ndarray]:
    """Strokes of an SVG drawn over the photo.

    Every subpath (each moveto) of every ``path``, and every ``polyline`` and ``line``, is one
    stroke, in document order, root -> tip as drawn. ``transform`` attributes of the element
    and its ``g``/``svg`` ancestors are composed, then the root ``viewBox`` is mapped onto the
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
        Malformed or unsafe XML (entity declarations), malformed path data / transforms, or
        no usable stroke.
    """
    root = _parse_xml(text, source)
    if _local(root.tag) != "svg":
        raise StrokeError(f"{source}: root element is {root.tag!r}, not an SVG <svg>")
    strokes: list[np.ndarray] = []

    def to_px(p: np.ndarray, ctm: np.ndarray) -> np.ndarray:
        return p @ ctm[:2, :2].T + ctm[:2, 2]

    def add(segments: list[np.ndarray], ctm: np.ndarray) -> None:
        strokes.append(_flatten([to_px(s, ctm) for s in segments], tolerance_px))

    def what(el: Element, name: str) -> str:
        ident = el.get("id")
        label = f"<{name} id={ident!r}>" if ident else f"<{name}>"
        return f"stroke {len(strokes) + 1} ({label})"

    def walk(el: Element, ctm: np.ndarray) -> None:
        name = _local(el.tag)
        if name is None or name in _SKIP or _hidden(el):
            return
        ctm = ctm @ parse_transform(el.get("transform"), source)
        if name == "svg" and el is not root:
            x = _length(el.get("x"), source, "svg x") or 0.0
            y = _length(el.get("y"), source, "svg y") or 0.0
            ctm = ctm @ _affine(1, 0, 0, 1, x, y)
        if name == "path":
            d = el.get("d") or ""
            for sub in parse_path_data(d, source, what(el, "path")):
                add(sub, ctm)
        elif name == "polyline":
            nums = _numbers(el.get("points") or "", source, what(el, "polyline"))
            if len(nums) % 2:
                raise StrokeError(f"{source}: {what(el, 'polyline')}: odd number of coordinates")
            if nums:
                strokes.append(_dedupe(to_px(np.array(nums).reshape(-1, 2), ctm)))
        elif name == "line":
            label = what(el, "line")
            c = [_length(el.get(k, "0"), source, label) for k in ("x1", "y1", "x2", "y2")]
            if any(v is None for v in c):
                raise StrokeError(f"{source}: {what(el, 'line')}: relative coordinates unsupported")
            strokes.append(_dedupe(to_px(np.array([c[:2], c[2:]], dtype=np.float64), ctm)))
        for child in el:
            walk(child, ctm)

    walk(root, _viewbox_transform(root, source, image_size))
    if not strokes:
        raise StrokeError(f"{source}: no usable paths (need <path>, <polyline> or <line> strokes)")
    return strokes


# --------------------------------------------------------------------------------------------
# JSON
# --------------------------------------------------------------------------------------------


def parse_json_strokes(
    text: str, source: str = "strokes.json"
) -> tuple[list[np.ndarray], tuple[int, int] | None]:
    """Strokes of DESIGN §5's JSON: ``{"image": {"width", "height"}, "strokes": [{"points":
    [[u, v], ...]}, ...]}`` ("image" optional; a stroke may also be a bare list of points).

    Returns
    -------
    strokes : list of (m, 2) float64 px.
    image_size : (width, height) or None.
    """
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise StrokeError(f"{source}: invalid JSON ({exc.msg} at line {exc.lineno})") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("strokes"), list):
        raise StrokeError(f"{source}: expected an object with a 'strokes' list")
    size = None
    if doc.get("image") is not None:
        img = doc["image"]
        try:
            size = (int(img["width"]), int(img["height"]))
            ok = size[0] == img["width"] and size[1] == img["height"] and min(size) > 0
        except (KeyError, TypeError, ValueError):
            ok = False
        if not ok:
            raise StrokeError(f"{source}: 'image' must be {{'width': int > 0, 'height': int > 0}}")
    strokes = []
    for k, item in enumerate(doc["strokes"], start=1):
        pts = item.get("points") if isinstance(item, dict) else item
        try:
            arr = np.array(pts, dtype=np.float64)
        except (TypeError, ValueError):
            arr = None
        if arr is None or arr.ndim != 2 or arr.shape[1] != 2:
            raise StrokeError(f"{source}: stroke {k}: 'points' must be a list of [u, v] pairs")
        strokes.append(arr)
    if not strokes:
        raise StrokeError(f"{source}: the 'strokes' list is empty")
    return strokes, size


# --------------------------------------------------------------------------------------------
# Validation and preprocessing
# --------------------------------------------------------------------------------------------


def _segments_hit_rect(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """True if any segment of polyline p (m, 2) touches the box [lo, hi] (Liang-Barsky)."""
    if len(p) == 1:
        return bool(np.all((p[0] >= lo) & (p[0] <= hi)))
    a, d = p[:-1], np.diff(p, axis=0)
    pp = np.concatenate([-d, d], axis=1)  # (S, 4): -dx, -dy, dx, dy
    qq = np.concatenate([a - lo, hi - a], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = qq / pp
    t0 = np.max(np.where(pp < 0, r, 0.0), axis=1)
    t1 = np.min(np.where(pp > 0, r, 1.0), axis=1)
    parallel_out = np.any((pp == 0) & (qq < 0), axis=1)
    return bool(np.any((t0 <= t1) & ~parallel_out))


def validate_strokes(strokes: Any, image_size: Any, source: str = "strokes") -> list[str]:
    """Check strokes; raise on unusable ones, return warnings for suspicious ones.

    Errors (:class:`StrokeError`, one line with ``source`` and the 1-based stroke number):
    no strokes; not an (m, 2) array; NaN/inf; fewer than 2 distinct points; entirely outside
    the image (no segment touches [-0.5, W - 0.5] x [-0.5, H - 0.5]). Warnings: a stroke
    partly outside the image (kept as drawn, §3.2). ``image_size=None`` skips the bounds tests.
    """
    if strokes is None or len(strokes) == 0:
        raise StrokeError(f"{source}: no strokes")
    warnings = []
    if image_size is not None:
        w, h = image_size
        lo, hi = np.array([-0.5, -0.5]), np.array([w - 0.5, h - 0.5])
    for k, s in enumerate(strokes, start=1):
        p = np.asarray(s, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2 or len(p) == 0:
            raise StrokeError(f"{source}: stroke {k}: points must be (m, 2), got shape {p.shape}")
        if not np.all(np.isfinite(p)):
            raise StrokeError(f"{source}: stroke {k}: contains NaN or infinite coordinates")
        if len(np.unique(p, axis=0)) < 2:
            raise StrokeError(f"{source}: stroke {k}: fewer than 2 distinct points")
        if image_size is None:
            continue
        inside = np.all((p >= lo) & (p <= hi), axis=1)
        if not inside.any() and not _segments_hit_rect(p, lo, hi):
            raise StrokeError(f"{source}: stroke {k}: lies entirely outside the {w}x{h} image")
        if not inside.all():
            warnings.append(
                f"{source}: stroke {k}: {int((~inside).sum())} of {len(p)} points outside the "
                f"{w}x{h} image (kept as drawn)"
            )
    return warnings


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


# --------------------------------------------------------------------------------------------
# Overlay
# --------------------------------------------------------------------------------------------


def _palette(n: int) -> list[tuple[int, int, int]]:
    hsv = np.zeros((1, max(n, 1), 3), np.uint8)
    hsv[0, :, 0] = (np.arange(max(n, 1)) * 180 // max(n, 1) + 15) % 180
    hsv[0, :, 1:] = 255
    return [tuple(int(c) for c in px) for px in cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0]]


def strokes_overlay(
    image: np.ndarray, strokes: Any, thickness: int = 2, arrow_px: float = 12.0
) -> np.ndarray:
    """Draw strokes on a copy of ``image``: polyline, arrow head at the tip, number at the root.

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
    for k, (s, color) in enumerate(zip(strokes, _palette(len(strokes)), strict=True), start=1):
        p = _dedupe(np.asarray(s, dtype=np.float64))
        fix = np.round(p * (1 << shift)).astype(np.int32)
        cv2.polylines(out, [fix], False, color, thickness, cv2.LINE_AA, shift)
        if len(p) >= 2:
            cum = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]
            back_s = max(0.0, cum[-1] - min(arrow_px, 0.5 * cum[-1]))
            back = np.array([np.interp(back_s, cum, p[:, 0]), np.interp(back_s, cum, p[:, 1])])
            b, t = (tuple(int(c) for c in np.round(x * (1 << shift))) for x in (back, p[-1]))
            cv2.arrowedLine(out, b, t, color, thickness, cv2.LINE_AA, shift, tipLength=1.0)
        root = tuple(int(c) for c in np.round(p[0]))
        cv2.circle(out, root, thickness + 1, color, -1, cv2.LINE_AA)
        org = (root[0] + 5, root[1] - 5)
        cv2.putText(out, str(k), org, cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(out, str(k), org, cv2.FONT_HERSHEY_SIMPLEX, 0.5, color, 1, cv2.LINE_AA)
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

"""The editor page in a real browser: Debian's headless Chromium driven by Playwright against
a uvicorn server on a free port. Strokes are drawn with mouse events; the test checks the
matches, that the preview appears and changes, undo, and the SVG Save writes.

Writes a screenshot after three strokes and the stroke -> preview latencies measured in the
page (``performance.now()``, reported, not asserted) to ``build/test-artifacts/``.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from editor_world import fresh_copy, shared_world

CHROMIUM = Path("/usr/bin/chromium")
ARTIFACTS = Path(__file__).resolve().parent.parent / "build" / "test-artifacts"


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    return shared_world(tmp_path_factory)


@pytest.fixture
def served(world, tmp_path):
    from hairgraph.editor.server import EditorServer
    from hairgraph.editor.session import EditSession

    w = fresh_copy(world, tmp_path)
    session = EditSession(w["graph"], {}, w["cache"], log=lambda text: None)
    server = EditorServer(session, port=0)
    server.start()
    try:
        yield w, session, server
    finally:
        server.stop()


@pytest.fixture
def page():
    from playwright.sync_api import sync_playwright

    assert CHROMIUM.is_file(), ("the browser tests need Debian's chromium (apt-get install "
                                "chromium; .ci/run installs it)")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), headless=True,
                                    args=["--no-sandbox"])
        try:
            yield browser.new_page(viewport={"width": 1280, "height": 900})
        finally:
            browser.close()


def draw(page, stroke, size: int) -> None:
    """Drag the mouse along ``stroke`` (image px) over the strokes canvas, root to tip."""
    box = page.locator("#strokes").bounding_box()

    def at(u, v):
        return (box["x"] + (u + 0.5) * box["width"] / size,
                box["y"] + (v + 0.5) * box["height"] / size)

    page.mouse.move(*at(*stroke[0]))
    page.mouse.down()
    for u, v in stroke[1:]:
        page.mouse.move(*at(u, v), steps=4)
    page.mouse.up()


def wait_for_preview(page, version: int) -> str:
    """Wait until the page shows the preview of state ``version``; the side view's data URL."""
    page.wait_for_function(
        "v => document.getElementById('preview-front').dataset.version == String(v)",
        arg=version, timeout=30_000)
    return page.get_attribute("#preview-side", "src")


def view_3d(page, version: int) -> str:
    """Wait until the WebGL view shows the preview of ``version``; its pixels as a data URL."""
    page.wait_for_function(
        "v => document.getElementById('view3d').dataset.version == String(v)", arg=version,
        timeout=30_000)
    return page.evaluate("document.getElementById('view3d').toDataURL()")


def test_draw_three_strokes_undo_one_and_save(served, page):
    from hairgraph.hair.strokes import parse_svg_strokes

    w, session, server = served
    size = session.image_size[0]
    page.goto(server.url)
    page.wait_for_selector("#stroke-list li")
    first = wait_for_preview(page, session.history.version)
    assert first.startswith("data:image/png;base64,")
    page.click("#stroke-list li button.delete")  # start from an empty set
    page.wait_for_function("() => document.querySelectorAll('#stroke-list li').length == 0")
    sides = [wait_for_preview(page, session.history.version)]
    empty_3d = view_3d(page, session.history.version)
    for k, stroke in enumerate(w["strokes"]):
        draw(page, stroke.tolist(), size)
        page.wait_for_function(f"() => document.querySelectorAll('#stroke-list li').length "
                               f"== {k + 1}")
        sides.append(wait_for_preview(page, session.history.version))
    # Strands appear with the first stroke; the second retrieves the same example (the same
    # field, the same preview); the third, afro, changes it.
    assert sides[1] != sides[0] and sides[3] != sides[2]
    assert [m.example for m in session.retrieval().matches] == ["bob_chin", "bob_chin", "afro"]
    assert "afro" in page.inner_text("#stroke-list li:nth-child(3)")
    drawn_3d = view_3d(page, session.history.version)
    assert drawn_3d != empty_3d  # the WebGL view shows the strands
    box = page.locator("#view3d").bounding_box()
    page.mouse.move(box["x"] + 60, box["y"] + 100)
    page.mouse.down()
    page.mouse.move(box["x"] + 160, box["y"] + 110, steps=5)
    page.mouse.up()
    assert page.evaluate("document.getElementById('view3d').toDataURL()") != drawn_3d  # turned
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    shot = ARTIFACTS / "editor_three_strokes.png"
    page.screenshot(path=str(shot), full_page=True)
    latencies = page.evaluate("window.hairgraphLatencies")
    (ARTIFACTS / "editor_latency.json").write_text(json.dumps(
        {"stroke_to_preview_ms": latencies}, indent=1))
    print(f"\nscreenshot {shot}; stroke -> preview latency (ms): "
          f"{', '.join(f'{x:.0f}' for x in latencies)}")
    assert len(latencies) >= 3

    page.click("#undo")
    page.wait_for_function("() => document.querySelectorAll('#stroke-list li').length == 2")
    page.click("#save")
    page.wait_for_function("() => document.getElementById('status').textContent"
                           ".startsWith('saved')")
    raw = parse_svg_strokes(w["svg"].read_text(), image_size=(size, size))
    assert len(raw) == 2
    for drawn, kept in zip(raw, session.history.current, strict=True):
        assert (drawn == kept.points).all()
    assert page.inner_text("#save") == "Saved"
    # The strokes drawn on the page, saved, and run through the graph: the same retrieval.
    from hairgraph.cli import main

    out = w["folder"] / "out"
    assert main(["run", str(w["graph"]), "--node", "ret", "-o", str(out), "--cache",
                 str(w["cache"]), "--progress", "none"]) == 0
    cooked = json.loads((out / "ret.retrieval.json").read_text())["strokes"]
    assert [(c["example"], c["strand"], c["distance_px"]) for c in cooked] == [
        (m.example, m.strand, m.distance_px) for m in session.retrieval().matches]

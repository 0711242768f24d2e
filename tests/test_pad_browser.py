"""The pad in a real browser: Playwright driving the system's Chromium (Debian's ``chromium``).

Two strokes are drawn with the mouse and one with synthetic pen ``PointerEvent``s carrying
pressure; the page plans them on the server and draws the plan and the simulated ink; the saved
file has increasing times and the pressures sent, and ``jaxcalli plan`` reads it. One server and
one browser for the module; screenshots are kept under the test's tmp folder (and copied to
``$JAXCALLI_PAD_SCREENSHOT`` when that is set, e.g. docs/pad.png for the README).

Without Chromium the first test installs it with apt-get (as .ci/run does), fails where that is
not possible, and the tests are skipped only where neither the browser nor apt is there.
"""

import io
import json
import math
import os
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")
playwright_api = pytest.importorskip("playwright.sync_api")

import jaxcalli.cli as cli  # noqa: E402
from jaxcalli.options import PlanOptions  # noqa: E402
from jaxcalli.pad.server import PadServer  # noqa: E402
from jaxcalli.pad.service import PadService  # noqa: E402


def _find_chromium() -> str | None:
    for candidate in (
        os.environ.get("JAXCALLI_CHROMIUM"),
        shutil.which("chromium"),
        "/usr/bin/chromium",
        shutil.which("chromium-browser"),
    ):
        if candidate and Path(candidate).is_file():
            return candidate
    return None


def _apt_install_chromium() -> str:
    """Install Debian's chromium as .ci/run does (as root, or through sudo); ``""`` or the error."""
    sudo = [] if os.geteuid() == 0 else (["sudo", "-n"] if shutil.which("sudo") else None)
    if sudo is None:
        return "not root and no sudo"
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    for cmd in (["apt-get", "update", "-qq"], ["apt-get", "install", "-y", "-qq", "--no-install-recommends", "chromium"]):
        proc = subprocess.run(sudo + cmd, env=env, capture_output=True, text=True, timeout=900)
        if proc.returncode != 0:
            return proc.stderr.strip()[-300:]
    return ""


def chromium_path() -> str:
    """The system Chromium; installed with apt-get first when it is missing and apt-get is there,
    so that the README's test command holds on a fresh Debian machine."""
    found = _find_chromium()
    if found:
        return found
    if shutil.which("apt-get"):
        problem = _apt_install_chromium()
        found = _find_chromium()
        if found:
            return found
        pytest.fail(f"Chromium is missing and apt-get could not install it ({problem}): apt-get install chromium")
    pytest.skip("no Chromium and no apt-get to install it; the browser tests need Debian's chromium")


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    srv = PadServer(PadService(tmp_path_factory.mktemp("pad") / "out", PlanOptions()), "127.0.0.1", 0).start()
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def browser():
    path = chromium_path()
    with playwright_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=path)
        yield b
        b.close()


@pytest.fixture
def page(browser, server):
    context = browser.new_context(viewport={"width": 1100, "height": 820})
    pg = context.new_page()
    errors = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.goto(server.url)
    pg.wait_for_selector("#status:has-text('Write a character')")
    yield pg
    context.close()
    assert not errors, errors


def canvas_box(page):
    return page.locator("#pad").bounding_box()


STEP_S = 0.03  # one pointer move every 30 ms, for the mouse and the pen alike


def paced(steps, send):
    """Call ``send(i)`` for i = 1..steps at ``STEP_S`` intervals from now (catching up when late),
    so that strokes drawn with different kinds of events keep one rhythm: the planner keeps the
    writer's rhythm, and a stroke written much faster than the others is flown faster."""
    start = time.perf_counter()
    for i in range(1, steps + 1):
        time.sleep(max(0.0, start + i * STEP_S - time.perf_counter()))
        send(i)


def mouse_stroke(page, u0, v0, u1, v1, steps=25):
    """A straight stroke with the mouse."""
    b = canvas_box(page)

    def at(i):
        return b["x"] + (u0 + (u1 - u0) * i / steps) * b["width"], b["y"] + (v0 + (v1 - v0) * i / steps) * b["height"]

    page.mouse.move(*at(0))
    page.mouse.down()
    paced(steps, lambda i: page.mouse.move(*at(i)))
    page.mouse.up()


PEN_PRESSURES = [0.2 + 0.6 * i / 28 for i in range(29)]


def pen_stroke(page):
    """A pen stroke of synthetic PointerEvents with :data:`PEN_PRESSURES`, at the mouse's pace."""
    b = canvas_box(page)
    n = len(PEN_PRESSURES) - 1

    def send(kind, i, pressure):
        u, v = 0.25 + 0.5 * i / n, 0.6 + 0.2 * math.sin(i / 8)
        page.dispatch_event(
            "#pad",
            kind,
            {
                "pointerId": 7,
                "pointerType": "pen",
                "isPrimary": True,
                "bubbles": True,
                "cancelable": True,
                "clientX": b["x"] + u * b["width"],
                "clientY": b["y"] + v * b["height"],
                "pressure": pressure,
                "buttons": 0 if kind == "pointerup" else 1,
            },
        )

    send("pointerdown", 0, PEN_PRESSURES[0])
    paced(n, lambda i: send("pointermove", i, PEN_PRESSURES[i]))
    send("pointerup", n, 0.0)


def colour_counts(png: bytes) -> tuple[int, int]:
    """(plan-red pixels, ink-dark pixels) of a screenshot."""
    from matplotlib import image

    rgb = image.imread(io.BytesIO(png), format="png")[..., :3] * 255
    red = (rgb[..., 0] > 180) & (rgb[..., 1] < 90) & (rgb[..., 2] < 90)
    dark = rgb.max(axis=-1) < 70
    return int(red.sum()), int(dark.sum())


def wait_status(page, text, timeout=240_000):
    """Wait until the status line says ``text`` (or an error, which fails the test with it)."""
    status = page.locator("#status")
    try:
        page.wait_for_selector(f"#status:has-text('{text}'), #status.error", timeout=timeout)
    except playwright_api.TimeoutError:
        pytest.fail(f"waited for {text!r}; the status says {status.inner_text()!r}")
    assert "error" not in (status.get_attribute("class") or ""), status.inner_text()


def set_small_options(page):
    page.fill("#opt-box", "0.3")
    page.dispatch_event("#opt-box", "change")
    page.fill("#opt-speed", "0.05")
    page.dispatch_event("#opt-speed", "change")
    page.uncheck("#opt-reseg")


def test_draw_plan_see_the_ink_save_and_replan_the_file(page, server, tmp_path):
    set_small_options(page)
    page.fill("#name", "ten")
    mouse_stroke(page, 0.2, 0.3, 0.8, 0.3)
    mouse_stroke(page, 0.5, 0.15, 0.5, 0.85)
    pen_stroke(page)
    assert "ten (3 strokes)" in page.locator("#chars").inner_text()
    before = page.locator("#pad").screenshot()

    page.click("#plan")
    wait_status(page, "Planned and flown")
    after = page.locator("#pad").screenshot(path=str(tmp_path / "pad-canvas.png"))
    page.screenshot(path=str(tmp_path / "pad.png"))
    if os.environ.get("JAXCALLI_PAD_SCREENSHOT"):
        shutil.copyfile(tmp_path / "pad.png", os.environ["JAXCALLI_PAD_SCREENSHOT"])
    red0, dark0 = colour_counts(before)
    red1, dark1 = colour_counts(after)
    assert red0 == 0 and dark0 == 0  # only the writing before the plan
    assert red1 > 300 and dark1 > 1000  # the planned path and the simulated ink are drawn
    stats = page.locator("#stats").inner_text()
    assert "Flight time" in stats and "Ink IoU" in stats and "path times" in stats
    assert "on the server" in page.locator("#timing").inner_text()

    page.click("#save")
    wait_status(page, "Saved")
    out = Path(server.service.out)
    doc = json.loads((out / "ten.strokes.json").read_text(encoding="utf-8"))
    assert (out / "ten.trajectory.json").is_file()
    assert [s["pointer"] for s in doc["strokes"]] == ["mouse", "mouse", "pen"]
    assert doc["frame"]["width"] == 1000 and doc["frame"]["y_down"] is True
    times = [s["t"] for s in doc["strokes"]]
    assert times[0][0] == 0.0
    for t in times:
        assert len(t) > 10 and np.all(np.diff(t) > 0)
    assert times[1][0] > times[0][-1] and times[2][0] > times[1][-1]  # strokes in writing order
    assert doc["strokes"][0]["pressure"] is None and doc["strokes"][1]["pressure"] is None  # a mouse has none
    np.testing.assert_allclose(doc["strokes"][2]["pressure"], PEN_PRESSURES, atol=1e-6)  # float32 in the browser

    assert (
        cli.main(
            [
                "plan",
                str(out / "ten.strokes.json"),
                "--out",
                str(tmp_path / "replan"),
                "--box",
                "0.3",
                "--writing-speed",
                "0.05",
                "--no-resegment",
                "--no-plot",
                "-q",
            ]
        )
        == 0
    )
    assert len(list((tmp_path / "replan").glob("*.trajectory.json"))) == 1


def test_several_characters_plan_as_one_batch_and_save_as_one_set(page, server):
    set_small_options(page)
    page.uncheck("#opt-ink")
    for name in ("one", "two"):
        if name == "two":
            page.click("#next")
        page.fill("#name", name)
        mouse_stroke(page, 0.2, 0.3, 0.8, 0.3)
        mouse_stroke(page, 0.5, 0.15, 0.5, 0.85)
    page.click("#plan-all")
    wait_status(page, "Planned.")
    assert page.locator("#chars").inner_text().count("planned") == 2
    page.click("#save-all")
    wait_status(page, "Saved")
    out = Path(server.service.out)
    for name in ("one", "two"):
        assert (out / f"{name}.strokes.json").is_file() and (out / f"{name}.trajectory.json").is_file()


def test_keyboard_and_phone_width(browser, server, tmp_path):
    context = browser.new_context(viewport={"width": 390, "height": 844}, has_touch=True)
    page = context.new_page()
    page.goto(server.url)
    page.wait_for_selector("#status:has-text('Write a character')")
    width = page.evaluate("[document.documentElement.scrollWidth, window.innerWidth]")
    assert width[0] <= width[1]  # nothing sticks out sideways
    b = canvas_box(page)
    assert 300 < b["width"] <= 390 and abs(b["width"] - b["height"]) < 1
    mouse_stroke(page, 0.2, 0.2, 0.7, 0.7)
    assert "1 stroke" in page.locator("#chars").inner_text()
    page.keyboard.press("Control+z")
    assert "0 strokes" in page.locator("#chars").inner_text()
    page.keyboard.press("Alt+n")
    assert page.locator("#chars li").count() == 2
    page.focus("#name")
    page.keyboard.press("Control+a")
    page.keyboard.type("bad name")
    assert page.get_attribute("#name", "aria-invalid") == "true"
    page.keyboard.press("Tab")  # from the name to the first button
    assert page.evaluate("document.activeElement.id") == "undo"
    mouse_stroke(page, 0.2, 0.2, 0.7, 0.7)
    page.keyboard.press("Control+Enter")  # refused on the page, before any request
    page.wait_for_selector("#status.error:has-text('cannot be a file name')")
    page.screenshot(path=str(tmp_path / "pad-phone.png"), full_page=True)
    context.close()


def test_without_the_token_the_page_says_how_to_open_it(browser, server):
    context = browser.new_context()
    page = context.new_page()
    page.goto(server.base_url + "/")
    page.wait_for_selector("#status.error:has-text('open the URL that jaxcalli pad printed')")
    context.close()

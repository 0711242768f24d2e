"""Remake docs/pad.png: 永 written on the pad with synthetic pen events, planned with the default
options (re-segmented, 1 m box) and flown, in Debian's Chromium driven by Playwright. It plans
twice (first under another name, so the second is planned again, not taken from the cache): the
picture shows the times of a compiled ("warm") plan, the pad's steady state.

Usage: ``python docs/pad_screenshot.py [--out docs/pad.png] [--chromium /usr/bin/chromium]``
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_pad import pad_strokes  # noqa: E402
from playwright.sync_api import sync_playwright  # noqa: E402

from jaxcalli.options import PlanOptions  # noqa: E402
from jaxcalli.pad.server import PadServer  # noqa: E402
from jaxcalli.pad.service import PadService  # noqa: E402

WRITE = """async ([x0, y0, w, h, strokes]) => {
  const c = document.getElementById('pad');
  for (const [k, s] of strokes.entries()) {
    const send = (type, i) => c.dispatchEvent(new PointerEvent(type, {
        pointerId: 10 + k, pointerType: 'pen', isPrimary: true, bubbles: true, cancelable: true,
        clientX: x0 + s.points[i][0] / 1000 * w, clientY: y0 + s.points[i][1] / 1000 * h,
        pressure: s.pressure[i], buttons: type === 'pointerup' ? 0 : 1}));
    send('pointerdown', 0);
    for (let i = 1; i < s.points.length; i++) { await new Promise((r) => setTimeout(r, 8)); send('pointermove', i); }
    send('pointerup', s.points.length - 1);
    await new Promise((r) => setTimeout(r, 300));
  }
}"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "docs" / "pad.png"))
    parser.add_argument("--chromium", default="/usr/bin/chromium")
    args = parser.parse_args()
    srv = PadServer(PadService(Path(tempfile.mkdtemp(prefix="pad-shot-")), PlanOptions()), "127.0.0.1", 0).start()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=args.chromium)
        page = browser.new_page(viewport={"width": 1100, "height": 820})
        page.goto(srv.url)
        page.wait_for_selector("#status:has-text('Write a character')")
        page.fill("#name", "warm-up")
        b = page.locator("#pad").bounding_box()
        page.evaluate(WRITE, [b["x"], b["y"], b["width"], b["height"], pad_strokes("永")])
        for name in ("warm-up", "永"):
            page.fill("#name", name)
            page.click("#plan")
            page.wait_for_selector("#status:has-text('Planned and flown'), #status.error", timeout=600_000)
            print(name, page.locator("#status").inner_text(), "|", page.locator("#timing").inner_text())
        page.screenshot(path=args.out)
        browser.close()
    srv.stop()
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

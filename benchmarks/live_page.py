"""The live page in headless Chromium with its 3D view: how often it sends input, and
how far a 2 s push of the stick moves the arm.

    python benchmarks/live_page.py [--seconds 2]

Starts `pointandgo serve` and Debian's Chromium as the browser tests launch it
(tests/browser/conftest.py), once compositing on SwiftShader's GPU process as a
browser with a GPU does, once in software (the worst case), opens a banana
session's live page, holds the forward key (I) for ``--seconds`` and prints the
page's own send rate (its latest report), whether it lowered its view, how long it
was slow, the view's animation frames a second during the push (each one of its
renders: viser draws on demand, and a moving arm asks for every frame), and the
distance the pinch moved against the cap (0.1 m/s). These are
figures of the machine and its load; tests/browser/test_live_page.py asserts the
effects (every press counts once, the push moves the arm), not these.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np
from playwright.sync_api import sync_playwright

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the browser tests' launch flags
from live_sessions import benchmark_server, post  # beside this script

from tests.browser.chromium import CHROMIUM, CHROMIUM_ARGS, SOFTWARE_COMPOSITING

CAP_M_S = 0.10
"""The pinch's speed cap at full stick (controllers/settings.py, linear_speed_m_s)."""
NO_REPORT = {"send_hz": float("nan"), "view_reduced": None, "slow_s": float("nan")}
"""Printed for a page that sent no report."""
COUNT_FRAMES = """() => {
  const raf = window.requestAnimationFrame.bind(window);
  window.pointandgoFramesRun = 0;
  window.requestAnimationFrame = (callback) =>
    raf((time) => { window.pointandgoFramesRun += 1; callback(time); });
}"""
"""Counts the view's animation frames, beneath the page's own frame cap (web/static/view-frames.js)."""
REPORT_WAIT_S = 60.0
"""Longest wait for the page to connect and send its first report (software WebGL)."""


def state(server: str, token: str) -> dict[str, Any]:
    with urllib.request.urlopen(f"{server}/api/sessions/{token}/state", timeout=10) as response:
        return dict(json.loads(response.read()))


def push(server: str, args: list[str], seconds: float) -> dict[str, Any]:
    """One live page in a Chromium launched with ``args``: its figures after a push."""
    token = str(post(f"{server}/api/sessions", {"scene": "banana", "system": "png"})["token"])
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, headless=True, args=args)
        page = browser.new_page(viewport={"width": 1280, "height": 760})
        page.set_default_timeout(1000 * REPORT_WAIT_S)
        page.goto(f"{server}/live/{token}")
        deadline = time.monotonic() + REPORT_WAIT_S
        while state(server, token)["client"] is None and time.monotonic() < deadline:
            time.sleep(0.2)
        page.locator("#hud h1").click()
        view = page.locator("#view").element_handle().content_frame()
        if view is None:
            raise RuntimeError("the live page has no 3D view")
        view.evaluate(COUNT_FRAMES)
        before = state(server, token)
        page.keyboard.down("KeyI")
        started = time.monotonic()
        time.sleep(seconds)
        frames = view.evaluate("window.pointandgoFramesRun ?? NaN")  # NaN: the view reloaded
        view_fps = frames / (time.monotonic() - started)
        page.keyboard.up("KeyI")
        time.sleep(1.0)  # the last samples arrive, the arm stops
        after = state(server, token)
        browser.close()
    moved_m = float(np.linalg.norm(np.subtract(after["pinch_pos"], before["pinch_pos"])))
    return {
        "client": after["client"],
        "view_fps": view_fps,
        "moved_mm": 1000 * moved_m,
        "cap_mm": 1000 * CAP_M_S * seconds,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0)
    options = parser.parse_args()
    columns = {"send Hz": 8, "reduced": 8, "slow s": 7, "view fps": 9, "moved mm": 9, "cap mm": 7}
    print(f"{'compositing':>11} " + " ".join(f"{name:>{width}}" for name, width in columns.items()))
    with benchmark_server() as server:
        for name, extra in (("gpu", []), ("software", SOFTWARE_COMPOSITING)):
            figures = push(server, [*CHROMIUM_ARGS, *extra], options.seconds)
            client = figures["client"] or {
                "send_hz": float("nan"),
                "view_reduced": None,
                "slow_s": float("nan"),
            }
            rate = f"{client['send_hz']:8.1f} {client['view_reduced']!s:>8} {client['slow_s']:7.1f}"
            moved = f"{figures['view_fps']:9.1f} {figures['moved_mm']:9.0f} {figures['cap_mm']:7.0f}"
            print(f"{name:>11} {rate} {moved}")


if __name__ == "__main__":
    main()

"""How the browser tests launch Debian's Chromium (and benchmarks/live_page.py with them)."""

import shutil

CHROMIUM: str = shutil.which("chromium") or "/usr/bin/chromium"
# WebGL and the page's compositing both on SwiftShader (software GPU) in the GPU
# process, as a browser with a GPU composites. With --disable-gpu the compositing is
# software too: each frame of the 3D view is then read back (glReadPixels) on the
# page's main thread, which waits for SwiftShader to finish drawing; traced here, that
# wait was 9.6 s of 10.5 s of main-thread work, and the page sent input ~6 times a
# second. SOFTWARE_COMPOSITING is that worst case, for the test that shows it.
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
SOFTWARE_COMPOSITING = ["--disable-gpu"]

"""Open the built documentation in a real browser and check what a reader sees.

    python docs/tools/browser_check.py docs/_build/html [--screenshots DIR]

Serves the site from 127.0.0.1 (http.server in a thread) and opens it in
Debian's headless Chromium through Debian's chromedriver (selenium). Every
host but 127.0.0.1 resolves to nothing, so a page that needs the web shows
it as an error. For each page it checks:

* no console message of level SEVERE (a script error, a failed load);
* every ``<img>`` has loaded (``complete`` and ``naturalWidth > 0``);
* every math element Sphinx wrote (``.math``) was typeset by MathJax into
  an ``mjx-container``, and pages that must show math have some.

and saves a full-page screenshot. Prints one line per page and a summary;
exits 1 on any failure.
"""

from __future__ import annotations

import argparse
import functools
import http.server
import shutil
import sys
import threading
import time
from pathlib import Path

# (page, must it show typeset math)
PAGES = [
    ("index.html", True),
    ("api/generated/spheremap.render.html", False),
    ("auto_examples/index.html", False),
    ("accuracy.html", True),
    ("auto_examples/plot_envmap_conversions.html", False),
]


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args: object) -> None:
        pass


def _serve(root: Path) -> tuple[http.server.ThreadingHTTPServer, str]:
    handler = functools.partial(_Quiet, directory=str(root))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, f"http://127.0.0.1:{server.server_address[1]}/"


def _driver(width: int = 1280, height: int = 900):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    binary = shutil.which("chromium") or "/usr/bin/chromium"
    driver_path = shutil.which("chromedriver") or "/usr/bin/chromedriver"
    options = webdriver.ChromeOptions()
    options.binary_location = binary
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                 f"--window-size={width},{height}", "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
                 "--no-first-run", "--disable-extensions", "--disable-background-networking"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(executable_path=driver_path), options=options)


_STATE = """
const imgs = Array.from(document.images);
return {
  ready: document.readyState,
  images: imgs.length,
  broken: imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.currentSrc || i.src),
  math: document.querySelectorAll('.math').length,
  typeset: document.querySelectorAll('mjx-container').length,
  untypeset: Array.from(document.querySelectorAll('.math')).filter(e => !e.querySelector('mjx-container')
      && !(e.tagName === 'MJX-CONTAINER')).length,
  mathjax: typeof window.MathJax === 'object' && !!(window.MathJax.startup),
};
"""


def check_page(driver, url: str, want_math: bool, shot: Path, timeout: float = 20.0) -> list[str]:
    driver.get(url)
    deadline = time.monotonic() + timeout
    while True:
        state = driver.execute_script(_STATE)
        settled = state["ready"] == "complete" and not state["broken"] and state["untypeset"] == 0
        if settled and (not want_math or state["typeset"] > 0) or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    # The page's height, for a screenshot of all of it.
    height = driver.execute_script("return Math.min(document.documentElement.scrollHeight, 6000)")
    driver.set_window_size(1280, max(900, int(height)))
    time.sleep(0.3)
    driver.save_screenshot(str(shot))
    driver.set_window_size(1280, 900)
    problems = []
    for entry in driver.get_log("browser"):
        if entry.get("level") == "SEVERE":
            problems.append(f"console error: {entry.get('message')}")
    problems += [f"image not loaded: {src}" for src in state["broken"]]
    if state["untypeset"]:
        problems.append(f"{state['untypeset']} of {state['math']} math elements not typeset by MathJax")
    if want_math and state["typeset"] == 0:
        problems.append("no typeset math (mjx-container) on a page that shows math")
    if state["images"] == 0 and "auto_examples" in url:
        problems.append("no images on a gallery page")
    return problems


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("site", type=Path)
    ap.add_argument("--screenshots", type=Path, default=None, help="default: SITE/../screenshots")
    args = ap.parse_args(argv)
    root = args.site.resolve()
    shots = (args.screenshots or root.parent / "screenshots").resolve()
    shots.mkdir(parents=True, exist_ok=True)
    server, base = _serve(root)
    failed = 0
    start = time.monotonic()
    driver = _driver()
    try:
        for page, want_math in PAGES:
            if not (root / page).is_file():
                print(f"FAIL {page}: not in the built site")
                failed += 1
                continue
            shot = shots / (page.replace("/", "_").removesuffix(".html") + ".png")
            problems = check_page(driver, base + page, want_math, shot)
            print(f"{'FAIL' if problems else 'ok  '} {page} (screenshot {shot.name})")
            for p in problems:
                print(f"       {p}")
            failed += bool(problems)
    finally:
        driver.quit()
        server.shutdown()
    print(f"browser check: {len(PAGES) - failed} passed, {failed} failed in {time.monotonic() - start:.1f} s; "
          f"screenshots in {shots}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

"""The oracle page (``tacit approve --web``) against the demo's length: how long headless
Chromium takes from navigation to the drawn timeline (``window.tacitTimelineMs``, the page's
``performance.now()`` when its first state is drawn), and from clicking a phase to its series
drawn (the per-feature plot is fetched when opened).

Demos: ``benchmarks/detection.py``'s long 120 Hz demos (reaches, lines, pauses, rotations,
shakes, wiping circles, default noise, a table) of 2.5, 5 and 10 minutes, detected, then served
in-process on 127.0.0.1 with a free port. Each length is loaded 3 times; the table prints the
best and the worst. Needs ``selenium``, ``chromium`` and ``chromedriver``.

    .venv/bin/python benchmarks/oracle.py
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from detection import long_demo  # noqa: E402

from tacit.features.config import DetectionConfig  # noqa: E402
from tacit.features.detect import detect, parameters  # noqa: E402
from tacit.features.detectors.signals import prepare  # noqa: E402
from tacit.features.io import FeatureSet, surface_to_dict  # noqa: E402
from tacit.features.oracle.server import Oracle, serve  # noqa: E402


def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium") or shutil.which("chromium-browser")
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1300,900"):
        options.add_argument(arg)
    return webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=options)


def load_times(driver, url: str, phase: str, runs: int = 3) -> tuple[list[float], list[float]]:
    """[ms] navigation -> timeline drawn, and click -> series drawn, per run."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    drawn, opened = [], []
    for _ in range(runs):
        driver.get("about:blank")
        driver.get(url)
        WebDriverWait(driver, 60).until(lambda d: d.execute_script("return window.tacitTimelineMs"))
        drawn.append(float(driver.execute_script("return window.tacitTimelineMs")))
        name = driver.find_element(By.CSS_SELECTOR, f'#list .row[data-id="{phase}"] .name')
        driver.execute_script("window.tacitOpened = null;")
        start = time.perf_counter()
        name.click()
        WebDriverWait(driver, 60).until(lambda d: d.execute_script("return window.tacitOpened"))
        opened.append(1000 * (time.perf_counter() - start))
    return drawn, opened


def main() -> None:
    driver = browser()
    print("| demo [min] | features | phases | timeline drawn [ms] best / worst | "
          "series drawn [ms] best / worst |")  # fmt: skip
    print("|---:|---:|---:|---:|---:|")
    try:
        for minutes in (2.5, 5.0, 10.0):
            demo, surfaces = long_demo(minutes)
            signals = prepare(demo, DetectionConfig())
            found = detect(demo, surfaces)
            with tempfile.TemporaryDirectory() as folder:
                fs = FeatureSet(tuple(found), None, parameters_of(signals),
                                tuple(surface_to_dict(s) for s in surfaces))  # fmt: skip
                oracle = Oracle(fs.to_dict(), Path(folder) / "approved.json", demo)
                urls: list[str] = []
                thread = threading.Thread(
                    target=serve, args=(oracle, "127.0.0.1", 0, urls.append), daemon=True
                )
                thread.start()
                while not urls:
                    time.sleep(0.05)
                phase = next(f.id for f in found if f.parent is None and f.kind == "movement")
                drawn, opened = load_times(driver, urls[0], phase)
                n_phases = sum(f.parent is None for f in found)
                print(
                    f"| {minutes:g} | {len(found)} | {n_phases} | {min(drawn):.0f} / "
                    f"{max(drawn):.0f} | {min(opened):.0f} / {max(opened):.0f} |",
                    flush=True,
                )
                token = urls[0].split("token=")[1]
                _quit(urls[0].split("/?")[0], token)
                thread.join(timeout=10)
    finally:
        driver.quit()


def parameters_of(signals):
    return parameters(DetectionConfig(), signals)


def _quit(base: str, token: str) -> None:
    import urllib.request

    req = urllib.request.Request(f"{base}/api/quit", data=b"{}", method="POST",
                                 headers={"X-Tacit-Token": token})  # fmt: skip
    urllib.request.urlopen(req, timeout=10).read()


if __name__ == "__main__":
    main()

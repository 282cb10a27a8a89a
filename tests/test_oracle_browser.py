"""The oracle page in a real browser: headless Chromium driven by Selenium (Debian's
``chromium`` and ``chromium-driver``) opens ``tacit approve --web``, accepts two phases, saves,
and the file equals what ``--accept`` writes. Skipped, saying why, without them."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tacit.cli import main
from tacit.core.fileio import read_json, write_json

pytestmark = pytest.mark.browser
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def browser():
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed")
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    driver_path = shutil.which("chromedriver")
    if not chromium or not driver_path:
        pytest.skip("chromium and chromedriver are needed (Debian: apt install chromium-driver)")
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1300,900"):
        options.add_argument(arg)
    try:
        driver = webdriver.Chrome(service=Service(driver_path), options=options)
    except Exception as err:  # a driver that cannot start its browser here
        pytest.skip(f"chromedriver could not start chromium: {str(err).splitlines()[0]}")
    yield driver
    driver.quit()


@pytest.fixture(scope="module")
def detected(tmp_path_factory):
    """A simulated carry_glass demo with its features (phases with details)."""
    folder = tmp_path_factory.mktemp("oracle")
    assert main(["simulate", "carry_glass", "--out", str(folder / "sim")]) == 0
    sim = folder / "sim"
    args = ["detect", str(sim / "demo.csv"), "--scene", str(sim / "scene.ply")]
    assert main(args + ["--out", str(folder / "features.json")]) == 0
    return folder


def _serve(features: Path, out: Path) -> tuple[subprocess.Popen, str]:
    cmd = [sys.executable, "-m", "tacit", "approve", str(features), "--web", "--out", str(out)]
    pipe = subprocess.PIPE
    proc = subprocess.Popen(cmd, stdout=pipe, stderr=pipe, text=True, cwd=ROOT)
    line = proc.stdout.readline()
    match = re.search(r"http://127\.0\.0\.1:\d+/\?token=\S+", line)
    if not match:
        proc.kill()
        pytest.fail(f"no URL printed: {line!r} {proc.stderr.read()}")
    return proc, match.group(0)


def _wait(driver, condition, seconds: float = 30.0):
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(driver, seconds).until(condition)


def test_accept_two_phases_and_save_as_the_flags_would(browser, detected):
    from selenium.webdriver.common.by import By

    out = detected / "web.json"
    proc, url = _serve(detected / "features.json", out)
    try:
        browser.get(url)
        _wait(browser, lambda d: d.find_element(By.TAG_NAME, "body").get_attribute("data-timeline"))
        rows = browser.find_elements(By.CSS_SELECTOR, "#list .row:not(.detail)")
        phases = [r.get_attribute("data-id") for r in rows]
        doc = read_json(detected / "features.json")
        assert phases == [f["id"] for f in doc["features"] if f["parent"] is None]
        assert len(browser.find_elements(By.CSS_SELECTOR, "#timeline rect")) == len(phases)
        # open the first movement: its details unfold, its series is drawn
        movement = next(p for p in phases if p.startswith("movement"))
        row = browser.find_element(By.CSS_SELECTOR, f'#list .row[data-id="{movement}"]')
        row.find_element(By.CSS_SELECTOR, ".toggle").click()
        details = browser.find_elements(By.CSS_SELECTOR, "#list .row.detail")
        n_details = sum(f["parent"] == movement for f in doc["features"])
        assert len(details) == n_details > 0
        browser.find_element(By.CSS_SELECTOR, f'#list .row[data-id="{movement}"] .name').click()
        _wait(browser, lambda d: movement in d.find_element(By.ID, "feature-title").text)
        chosen = phases[:2]
        for fid in chosen:
            browser.find_element(By.CSS_SELECTOR, f'#list .row[data-id="{fid}"] .accept').click()
        browser.find_element(By.ID, "save").click()
        _wait(browser, lambda d: d.find_element(By.TAG_NAME, "body").get_attribute("data-saved"))
        assert "2 approved" in browser.find_element(By.ID, "status").text
        browser.find_element(By.ID, "done").click()
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    flags = detected / "flags.json"
    args = ["approve", str(detected / "features.json"), "--accept", *chosen, "--out", str(flags)]
    assert main(args) == 0
    assert out.read_bytes() == flags.read_bytes()


def test_without_a_demo_the_page_says_so_and_shows_the_timeline(browser, detected):
    from selenium.webdriver.common.by import By

    doc = read_json(detected / "features.json")
    doc["demo"] = "missing.csv"
    write_json(detected / "nodemo.json", doc)
    proc, url = _serve(detected / "nodemo.json", detected / "nodemo-out.json")
    try:
        browser.get(url)
        _wait(browser, lambda d: d.find_element(By.TAG_NAME, "body").get_attribute("data-timeline"))
        notice = browser.find_element(By.ID, "notice").text
        assert notice.startswith("No demonstration") and "the timeline alone" in notice
        rects = browser.find_elements(By.CSS_SELECTOR, "#timeline rect")
        assert len(rects) == sum(f["parent"] is None for f in doc["features"]) > 0
        browser.get(url.split("?")[0])  # without the token: nothing
        assert "forbidden" in browser.find_element(By.TAG_NAME, "body").text
    finally:
        proc.kill()
        proc.wait(timeout=30)
    assert not (detected / "nodemo-out.json").exists()

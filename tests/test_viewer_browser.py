"""The live web viewer in a real browser: the server runs with
``--viewer-listen`` and ``--token``, a client steps a session, and headless
Chromium (Debian's ``chromium`` and ``chromium-driver``, driven by Selenium)
loads the page. Two screenshots a second apart show the session listed and the
canvas changed; the page opened with a wrong token lists nothing and draws
nothing, and the API gives it no data.

Chromium is installed by ``.ci/run``; elsewhere the test skips without it,
except under CI (``CI`` set), where a missing browser fails it.
Set ``UAVSIM_VIEWER_SCREENSHOT=docs/viewer.png`` to keep a screenshot (8 s later).
"""

from __future__ import annotations

import io
import os
import re
import shutil
import threading
import time
import urllib.error
import urllib.request

import numpy as np
import pytest

import uavsim
from uavsim.testing import ServerProcess, find_server_binary, free_port

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
TOKEN = "viewer-test-token"


def _need_browser():
    missing = [n for n, p in (("chromium", CHROMIUM), ("chromedriver", CHROMEDRIVER)) if p is None]
    try:
        import selenium  # noqa: F401
    except ImportError:
        missing.append("selenium")
    if missing:
        why = f"needs {', '.join(missing)} (apt-get install chromium chromium-driver; pip install selenium)"
        if os.environ.get("CI"):
            pytest.fail(why)
        pytest.skip(why)


@pytest.fixture(scope="module")
def viewer():
    """(viewer base URL, session id) while a client steps that session."""
    _need_browser()
    port = free_port()
    srv = ServerProcess(find_server_binary(), args=["--viewer-listen", f"127.0.0.1:{port}"], token=TOKEN)
    srv.start()
    stop = threading.Event()
    ready = threading.Event()
    box: dict = {}

    def step_forever():
        with uavsim.Client(srv.address, token=TOKEN) as client:
            with client.create_session("evade", num_worlds=4, seed=3, label="browser-test") as s:
                box["id"] = s.session_id
                agent = s.join("evader")
                agent.reset()
                ready.set()
                rng = np.random.default_rng(0)
                while not stop.is_set():
                    # Near hover with a little noise: long, varied flights.
                    agent.step(np.clip(0.59 + 0.05 * rng.standard_normal((4, 2)), 0.0, 1.0))
                    time.sleep(0.002)

    t = threading.Thread(target=step_forever, daemon=True)
    t.start()
    try:
        assert ready.wait(30), "the stepping client did not start"
        yield f"http://127.0.0.1:{port}", box["id"]
    finally:
        stop.set()
        t.join(timeout=10)
        srv.stop()


@pytest.fixture(scope="module")
def browser():
    _need_browser()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    # As root in a closed network: no sandbox, no background connections.
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--window-size=1280,1100",
    ):
        opts.add_argument(flag)
    driver = webdriver.Chrome(service=Service(executable_path=CHROMEDRIVER), options=opts)
    try:
        yield driver
    finally:
        driver.quit()


def _wait(predicate, timeout=20.0, what="condition"):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def _canvas_pixels(driver) -> np.ndarray:
    from PIL import Image
    from selenium.webdriver.common.by import By

    png = driver.find_element(By.ID, "view").screenshot_as_png
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def test_the_page_lists_the_session_and_draws_it_live(viewer, browser):
    from selenium.webdriver.common.by import By

    base, session_id = viewer
    browser.get(f"{base}/?token={TOKEN}")
    rows = _wait(
        lambda: [r for r in browser.find_elements(By.CSS_SELECTOR, "#sessions tbody tr") if session_id in r.text],
        what="the session in the table",
    )
    assert "evade" in rows[0].text and "browser-test" in rows[0].text
    # Frames arrive: the tally line counts ticks.
    _wait(lambda: re.search(r"tick \d+", browser.find_element(By.ID, "tally").text), what="a frame")
    first = _canvas_pixels(browser)
    time.sleep(1.0)
    second = _canvas_pixels(browser)
    changed = np.any(first != second, axis=-1).mean()
    assert changed > 0.0005, f"the canvas did not change in a second ({changed:.5f} of its pixels)"
    # Something beyond the background is drawn: the ground, the UAVs, the target.
    assert len(np.unique(second.reshape(-1, 3), axis=0)) > 10
    keep = os.environ.get("UAVSIM_VIEWER_SCREENSHOT")
    if keep:
        time.sleep(8.0)  # longer trails for the picture
        browser.save_screenshot(keep)


def test_a_wrong_token_gets_no_data(viewer, browser):
    from selenium.webdriver.common.by import By

    base, session_id = viewer
    browser.get(f"{base}/?token=wrong")
    status = _wait(
        lambda: (
            "unauthorized" in browser.find_element(By.ID, "status").text and browser.find_element(By.ID, "status").text
        ),
        what="the refusal",
    )
    assert "invalid bearer token" in status
    assert session_id not in browser.find_element(By.ID, "sessions").text
    assert browser.find_elements(By.CSS_SELECTOR, "#sessions tbody tr") == []
    # Nothing is drawn: the canvas is its background colour alone.
    assert len(np.unique(_canvas_pixels(browser).reshape(-1, 3), axis=0)) <= 2
    for path in ("/api/sessions?token=wrong", f"/api/sessions/{session_id}/frames?token=wrong", "/api/sessions"):
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(base + path, timeout=5)
        assert err.value.code == 401
        assert session_id.encode() not in err.value.read()

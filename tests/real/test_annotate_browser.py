"""The annotation tool driven end to end in headless Chromium (Debian's ``chromium`` and ``chromium-driver``,
which ``.ci/run`` installs): open the page, click a keypoint, mark a frame, reload, save, validate the file.

A missing browser FAILS this test (it does not skip): the tool's page is only tested here.
"""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

from buds.cli.main import main
from buds.data.keypoints import read_keypoint_set
from buds.data.restab import read_restab_set
from buds.real.annotation_server import AnnotationServer
from buds.real.annotation_store import AnnotateConfig

from .annotate_data import episodes_file, images_folder

CHROMIUM, CHROMEDRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=900,760",
)


@pytest.fixture
def browser(tmp_path):
    missing = [p for p in (CHROMIUM, CHROMEDRIVER) if not os.path.exists(p)]
    if missing or shutil.which("chromium") is None:
        pytest.fail(
            f"headless Chromium is needed for the annotation tool's test and {missing or 'chromium'} is missing: "
            f"apt-get install -y chromium chromium-driver (.ci/run does this)"
        )
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        pytest.fail("selenium is missing: pip install -e '.[dev]'")
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={tmp_path / 'chromium-profile'}")
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver.set_page_load_timeout(30)
    yield driver
    driver.quit()


def _wait(driver, cond, timeout=10):
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(driver, timeout).until(cond)


def _text(driver, element_id: str, contains: str):
    from selenium.webdriver.common.by import By

    _wait(driver, lambda d: contains in d.find_element(By.ID, element_id).text)
    return driver.find_element(By.ID, element_id).text


def _click_at(driver, element, u_frac: float, v_frac: float):
    """Click ``element`` at a fraction of its size from its top-left corner."""
    from selenium.webdriver.common.action_chains import ActionChains

    w, h = element.size["width"], element.size["height"]
    ActionChains(driver).move_to_element_with_offset(element, u_frac * w - w / 2, v_frac * h - h / 2).click().perform()


def test_keypoints_in_the_browser(browser, tmp_path, capsys):
    from selenium.webdriver.common.by import By

    folder = images_folder(tmp_path / "frames")
    out = tmp_path / "keypoints.hdf5"
    server = AnnotationServer(AnnotateConfig(folder, out, "images", kind="stabilizing")).start()
    try:
        browser.get(server.url)
        _text(browser, "label", "not labelled")
        img = browser.find_element(By.ID, "img")
        _wait(browser, lambda d: d.execute_script("return arguments[0].naturalWidth", img) == 80)
        _click_at(browser, img, 0.5, 0.5)  # the yellow square's middle: pixel (40, 30) of the 80x60 image
        label = _text(browser, "label", "keypoint (")
        u, v = (float(x) for x in label.split("keypoint (")[1].rstrip(")").split(", "))
        assert abs(u - 40.0) < 1.0 and abs(v - 30.0) < 1.0
        browser.find_element(By.ID, "next").click()
        _text(browser, "label", "000001_rgb.png: not labelled")
        _click_at(browser, browser.find_element(By.ID, "img"), 0.25, 0.75)
        _text(browser, "label", "keypoint (")
        browser.refresh()  # the page reloads its state from the server: same item, same label
        _text(browser, "status", "item 2 / 3, labelled 2")
        assert browser.find_element(By.ID, "mark").is_displayed()
        assert browser.get_screenshot_as_png()[:4] == b"\x89PNG"
        browser.find_element(By.ID, "save").click()
        _text(browser, "status", "saved 2 to")
    finally:
        server.stop()
    assert main(["data", "validate", str(out)]) == 0
    assert "ok" in capsys.readouterr().out
    ks = read_keypoint_set(out)
    np.testing.assert_allclose(ks.keypoints, [[40.0, 30.0], [20.0, 45.0]], atol=1.0)


def test_restab_frame_in_the_browser(browser, tmp_path, capsys):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    source = episodes_file(tmp_path / "rollouts.hdf5", n=2, steps=12)
    out = tmp_path / "restab.hdf5"
    server = AnnotationServer(AnnotateConfig(source, out, "episodes")).start()
    try:
        browser.get(server.url)
        _text(browser, "label", "demo_0: not labelled")
        slider = browser.find_element(By.ID, "slider")
        for _ in range(8):
            slider.send_keys(Keys.ARROW_RIGHT)
        _text(browser, "frameNo", "8")
        browser.find_element(By.ID, "mark_frame").click()
        _text(browser, "label", "restabilize from frame 8")
        browser.refresh()
        _text(browser, "label", "demo_0: restabilize from frame 8")
        assert browser.find_element(By.ID, "slider").get_attribute("value") == "8"
        browser.find_element(By.ID, "next").click()
        _text(browser, "label", "demo_1: not labelled")
        browser.find_element(By.ID, "never").click()
        _text(browser, "label", "never needed")
        browser.find_element(By.ID, "save").click()
        _text(browser, "status", "saved 2 to")
    finally:
        server.stop()
    assert main(["data", "validate", str(out)]) == 0
    assert "ok" in capsys.readouterr().out
    rs = read_restab_set(out)
    assert rs.labels[rs.episodes == 0].tolist() == [0] * 8 + [1] * 4
    assert rs.labels[rs.episodes == 1].sum() == 0

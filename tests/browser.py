"""Headless Chromium for the report tests through selenium and the system's chromedriver, and its screenshots as
pixel arrays through Pillow."""

from __future__ import annotations

import io
import shutil
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

CHROME_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
               "--disable-component-update", "--disable-sync", "--disable-quic", "--enable-unsafe-swiftshader"]


def available() -> bool:
    """Chromium, its driver and selenium are installed (``scripts/setup.sh`` installs them)."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        return False
    return bool(shutil.which("chromium") and shutil.which("chromedriver"))


class Session:
    """One browser session: :meth:`open` a file, :meth:`js` to run a script, :meth:`errors`, :meth:`screenshot`."""

    def __init__(self, driver):
        self.driver = driver

    def open(self, path: Path) -> None:
        self.driver.get(Path(path).resolve().as_uri())

    def js(self, script: str, *args):
        return self.driver.execute_script(script, *args)

    def wait(self, script: str, timeout: float = 20.0):
        """The first truthy value of ``script`` (polled), or AssertionError."""
        end = time.monotonic() + timeout
        while True:
            value = self.js(script)
            if value or time.monotonic() > end:
                assert value, f"timed out waiting for: {script}"
                return value
            time.sleep(0.2)

    def errors(self) -> list[dict]:
        """The browser console's SEVERE entries since the last call."""
        return [e for e in self.driver.get_log("browser") if e.get("level") == "SEVERE"]

    def screenshot(self) -> bytes:
        """The viewport as PNG bytes."""
        return self.driver.get_screenshot_as_png()


@contextmanager
def chromium(profile: Path, window: str = "1400,1000"):
    """A :class:`Session` of headless Chromium (``window``: "width,height") with its own profile folder; driver and
    browser ended on exit."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium")
    for arg in [*CHROME_ARGS, f"--window-size={window}", f"--user-data-dir={profile}"]:
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(options=options, service=Service(executable_path=shutil.which("chromedriver")))
    driver.set_script_timeout(60)
    try:
        yield Session(driver)
    finally:
        driver.quit()


def png_rgb(png: bytes) -> np.ndarray:
    """(height, width, 3) uint8 pixels of a PNG screenshot."""
    from PIL import Image

    with Image.open(io.BytesIO(png)) as img:
        return np.asarray(img.convert("RGB")).copy()

"""Headless Chromium (Debian's ``chromium`` and ``chromium-driver``) driven by selenium.

:func:`chromium` starts it with a fresh profile and without the background services
(component updates, sync, QUIC, first-run) that misbehave on a machine without internet.
:func:`missing` says why it cannot start here, or returns None.
"""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
    "--window-size=1400,1000",
)


def missing() -> str | None:
    """Why the browser tests cannot run here (None when they can)."""
    if importlib.util.find_spec("selenium") is None:
        return "selenium is not installed (pip install -e '.[dev]')"
    for path in (CHROMIUM, CHROMEDRIVER):
        if not Path(path).is_file():
            return (f"{path} not found: install headless Chromium with "
                    "'apt-get install -y chromium chromium-driver' (.ci/run does, as root)")
    return None


def chromium(profile_dir: Path):
    """A selenium Chrome driver on headless Chromium with a fresh profile in ``profile_dir``;
    its performance log records every network request (``driver.get_log("performance")``)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={profile_dir}")
    options.set_capability("goog:loggingPrefs", {"performance": "ALL"})
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)

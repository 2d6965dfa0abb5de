"""A real headless browser for tests of HTML pages: Debian's chromium driven by playwright (no download)."""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import pytest

CHROMIUM_ARGS = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
                 '--disable-background-networking', '--disable-component-update', '--disable-sync',
                 '--disable-default-apps', '--metrics-recording-only']


@dataclass
class PageResult:
    screenshot: bytes
    console_errors: list[str] = field(default_factory=list)
    page_errors: list[str] = field(default_factory=list)
    failed_requests: list[str] = field(default_factory=list)
    title: str = ''
    text: str = ''
    images: int = 0
    images_loaded: int = 0


def chromium_path() -> str:
    path = shutil.which('chromium') or shutil.which('chromium-browser')
    if path is None:
        pytest.skip('chromium is not installed (tools/bootstrap.sh installs it as root)')
    return path


def open_page(html: str | Path, width: int = 1400, height: int = 1000) -> PageResult:
    """Load a local HTML file in headless chromium; collect console errors and a full-page screenshot."""
    from playwright.sync_api import sync_playwright

    url = Path(html).resolve().as_uri()
    with tempfile.TemporaryDirectory() as profile, sync_playwright() as pw:
        browser = pw.chromium.launch_persistent_context(profile, executable_path=chromium_path(),
                                                        args=CHROMIUM_ARGS, headless=True,
                                                        viewport={'width': width, 'height': height})
        try:
            page = browser.new_page()
            res = PageResult(b'')
            page.on('console', lambda m: res.console_errors.append(m.text) if m.type == 'error' else None)
            page.on('pageerror', lambda e: res.page_errors.append(str(e)))
            page.on('requestfailed', lambda r: res.failed_requests.append(r.url))
            page.goto(url, wait_until='load')
            res.title = page.title()
            res.text = page.inner_text('body')
            res.images = page.evaluate('document.images.length')
            res.images_loaded = page.evaluate(
                'Array.from(document.images).filter(i => i.complete && i.naturalWidth > 0).length')
            res.screenshot = page.screenshot(full_page=True)
        finally:
            browser.close()
    return res

"""The browser the view tests use is Debian's Chromium, and it really renders and reports."""

from __future__ import annotations

from tests.browser import BrowserPage


def test_debian_chromium_renders_a_page_and_reports_its_errors(page: BrowserPage, chromium) -> None:  # type: ignore[no-untyped-def]
    assert chromium.version.split(".")[0].isdigit()
    page.set_content("<canvas id=c width=40 height=20></canvas><script>"
                     "const g=document.getElementById('c').getContext('2d');"
                     "g.fillStyle='rgb(255,0,0)';g.fillRect(0,0,40,20);</script>")  # fmt: skip
    red = page.evaluate("document.getElementById('c').getContext('2d').getImageData(5,5,1,1).data[0]")
    assert red == 255
    page.assert_clean()
    page.evaluate("console.error('boom')")
    page.wait_for_timeout(50)
    assert any("boom" in p for p in page.problems)

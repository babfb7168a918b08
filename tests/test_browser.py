"""The documentation site and the reproduction report, opened in a real browser (headless
Chromium through Selenium and Debian's chromium-driver), and the site's internal links.

The site is the one the README's build command writes (``docs/_build/html``); CI builds it
before the tests and sets ``SQPGLIDE_REQUIRE_BROWSER=1``, which turns a missing browser or site
into a failure instead of a skip.
"""
import functools
import http.server
import os
import re
import shutil
import threading
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

ROOT = Path(__file__).resolve().parents[1]
SITE = ROOT / "docs" / "_build" / "html"
REQUIRED = os.environ.get("SQPGLIDE_REQUIRE_BROWSER") == "1"
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--window-size=1280,2000")

pytestmark = pytest.mark.browser


def _need(condition, why: str):
    if not condition:
        if REQUIRED:
            pytest.fail(why)
        pytest.skip(why)


def _site():
    _need((SITE / "index.html").is_file(),
          "the site is not built (python -m sphinx -W -b html docs docs/_build/html)")
    return SITE


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    chromium, driver = shutil.which("chromium"), shutil.which("chromedriver")
    _need(chromium and driver, "needs Debian's chromium and chromium-driver")
    try:
        from selenium import webdriver
    except ImportError:
        _need(False, "needs selenium (the test extra)")
    opts = webdriver.ChromeOptions()
    opts.binary_location = chromium
    for flag in CHROMIUM_FLAGS:
        opts.add_argument(flag)
    opts.add_argument(f"--user-data-dir={tmp_path_factory.mktemp('chromium')}")
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    d = webdriver.Chrome(options=opts, service=webdriver.ChromeService(executable_path=driver))
    d.set_page_load_timeout(60)
    yield d
    d.quit()


@pytest.fixture(scope="module")
def server():
    """A static file server on 127.0.0.1 (a free port) over the repository's built site and the
    report directories the tests make; stopped at the end."""
    roots = {}

    class Handler(http.server.SimpleHTTPRequestHandler):
        def translate_path(self, path):
            parts = urlsplit(path).path.lstrip("/").split("/", 1)
            base = roots.get(parts[0])
            if base is None:
                return str(ROOT / "nonexistent")
            return str(base / unquote(parts[1] if len(parts) > 1 else ""))

        def log_message(self, *args):
            pass
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    th = threading.Thread(target=httpd.serve_forever, daemon=True)
    th.start()
    yield roots, f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()
    httpd.server_close()


def _open(browser, url: str) -> dict:
    """Load ``url``; its console errors and, per image, (source, natural width)."""
    browser.get(url)
    browser.execute_script("return new Promise(r => { if (document.readyState === 'complete') r(); "
                           "else window.addEventListener('load', () => r()); })")
    errors = [e["message"] for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    images = browser.execute_script("return Array.from(document.images)"
                                    ".map(i => [i.currentSrc || i.src, i.complete ? i.naturalWidth : 0])")
    tables = browser.execute_script("return document.querySelectorAll('table').length")
    return {"errors": errors, "images": images, "tables": tables, "title": browser.title}


def test_the_site_index_and_a_notebook_page_render_with_their_images(browser, server):
    roots, base = server
    roots["site"] = _site()
    index = _open(browser, f"{base}/site/index.html")
    assert index["errors"] == [] and "sqpglide" in index["title"]
    assert all(w > 0 for _, w in index["images"]), index["images"]
    page = _open(browser, f"{base}/site/notebooks/03_anatomy_of_an_sqp_iteration.html")
    assert page["errors"] == []
    assert page["images"] and all(w > 0 for _, w in page["images"]), page["images"]
    api = _open(browser, f"{base}/site/api.html")
    assert api["errors"] == []
    text = browser.find_element("tag name", "body").text
    for option in ("maxiter", "hessian", "convexify", "qp_fallback"):     # minimize's options table
        assert option in text


def test_every_notebook_page_embeds_a_figure():
    site = _site()
    pages = sorted((site / "notebooks").glob("*.html"))
    notebooks = sorted((ROOT / "docs" / "notebooks").glob("*.py"))
    assert len(pages) == len(notebooks) >= 13
    for page in pages:
        html = page.read_text()
        assert re.search(r"<img[^>]+src=\"[^\"]+\.(png|svg)\"", html), f"{page.name}: no figure"
        assert "Exercises" in html and "What this notebook teaches" in html, page.name


def test_the_reproduction_report_renders_its_tables_and_figures(browser, server, tmp_path):
    from sqpglide.cli import main
    out = tmp_path / "results"
    assert main(["reproduce", "--only", "max_de,nonuniform_N10", "--out", str(out), "--quiet"]) == 0
    assert (out / "index.html").is_file()
    roots, base = server
    roots["report"] = out
    page = _open(browser, f"{base}/report/index.html")
    assert page["errors"] == []
    assert page["tables"] >= 3                   # Tables 4.4, 4.5 and the runs
    assert len(page["images"]) >= 7 and all(w > 0 for _, w in page["images"]), page["images"]
    text = browser.find_element("tag name", "body").text
    assert "nonuniform_N10" in text and "kkt" in text and "thesis" in text


class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.links, self.ids = [], set()

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a:
            self.ids.add(a["id"])
        for key in ("href", "src"):
            if a.get(key) and tag in ("a", "img", "link", "script"):
                self.links.append(a[key])


@functools.lru_cache(maxsize=None)
def _parsed(path: Path) -> _Links:
    p = _Links()
    p.feed(path.read_text(errors="replace"))
    return p


def test_the_sites_internal_links_resolve():
    """Every relative link of every page points to a file of the site, and its #anchor exists."""
    site = _site()
    broken = []
    for page in site.rglob("*.html"):
        if "_static" in page.relative_to(site).parts:       # the theme's templates, not pages
            continue
        for link in _parsed(page).links:
            parts = urlsplit(link)
            if parts.scheme or parts.netloc or link.startswith(("mailto:", "javascript:", "data:")):
                continue
            target = page if not parts.path else (page.parent / unquote(parts.path)).resolve()
            if not target.exists():
                broken.append(f"{page.relative_to(site)}: {link}")
            elif parts.fragment and target.suffix == ".html" and parts.fragment not in _parsed(target).ids:
                broken.append(f"{page.relative_to(site)}: {link} (no such anchor)")
    assert not broken, "\n".join(broken[:30])

"""The course website in a real browser: build/site/ (make site) served on localhost, opened in headless Chromium.

    make test-site      builds the site (make site), then runs this file

Every page must load without a console error, show every picture and animation, link only to pages and anchors
that exist, have its math typeset, and load nothing from another host (the browser cannot reach one: every host
name but 127.0.0.1 resolves to nothing). The site's search box must find "replay buffer". Screenshots of three
pages go to build/site-screens/.

COURSE_SITE=dist/student-site checks the student edition (make release-site) instead of build/site/.

Skips, saying why, without a built site or without Debian's chromium and chromium-driver (apt-get install -y chromium
chromium-driver) and Selenium (docs/site-requirements.txt). `make test` does not build the site (it needs the
executed notebooks: 10 minutes or more), so in a fresh clone, as in CI, this file skips; where a site is built, it
runs (about 30 s).
"""

from __future__ import annotations

import functools
import http.server
import os
import re
import shutil
import threading
import urllib.error
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parent.parent
# COURSE_SITE=dist/student-site checks the student edition (make release-site) instead
SITE = ROOT / os.environ.get("COURSE_SITE", "build/site")
STAGED_NOTEBOOKS = ROOT / "build" / f"{SITE.name}-src" / "notebooks"  # the notebooks the pages were built from
SCREENS = ROOT / "build" / f"{SITE.name}-screens"  # build/site-screens/, build/student-site-screens/
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
PICTURES = ("image/png", "image/gif", "image/jpeg", "image/svg+xml")
# TeX that MathJax should have turned into math: $...$, \( or \[, or a command, anywhere outside code.
RAW_MATH = re.compile(
    r"\$[^$\s][^$\n]{0,200}\$|\\[(\[]|\\(frac|mathbb|mathrm|mathcal|text|left|right|nabla|sum|theta|mu|sigma|tau|"
    r"gamma|pi|leftarrow|cdot|hat|bar|sqrt|infty|approx|operatorname|mathbf|in|le|ge)\b"
)
EXTERNAL = re.compile(r"^(https?:)?//", re.IGNORECASE)

# After the load: every image asked for at once (no lazy loading) and settled, MathJax done typesetting.
SETTLE = """
const done = arguments[arguments.length - 1];
const images = [...document.images].filter(img => !img.complete).map(img => {
  img.loading = "eager";
  return new Promise(ok => { img.onload = img.onerror = ok; });
});
const math = window.MathJax && MathJax.startup ? MathJax.startup.promise : null;
Promise.all([...images, math]).then(() => done(true), () => done(false));
"""
# What the page shows: its broken images, its links, its pictures, and the text outside code and typeset math.
INSPECT = """
const text = (document.querySelector("main") || document.body).cloneNode(true);
text.querySelectorAll("pre, code, script, style, mjx-container, textarea, .MathJax").forEach(e => e.remove());
return {
  broken: [...document.images].filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.getAttribute("src")),
  links: [...document.querySelectorAll("a[href]")].map(a => a.href),
  nav: [...document.querySelectorAll("nav.bd-docs-nav a[href]")].map(a => a.href),
  pictures: document.querySelectorAll(".cell_output img").length,
  gifs: [...document.images].filter(i => /\\.gif$/i.test(i.src)).length,
  text: text.textContent,
  math: document.querySelectorAll("mjx-container").length,
  mathjax: !!window.MathJax,
};
"""


@dataclass
class Visit:
    """What one page showed in the browser."""

    page: str
    errors: list[str] = field(default_factory=list)  # the console's SEVERE entries
    broken: list[str] = field(default_factory=list)  # images that did not load
    links: list[str] = field(default_factory=list)
    nav: list[str] = field(default_factory=list)  # the sidebar's links, as the reader sees them, in order
    pictures: int = 0  # images of the notebook's outputs
    gifs: int = 0
    raw_math: list[str] = field(default_factory=list)
    math: int = 0  # typeset formulas
    mathjax: bool = False


class QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format, *args):  # noqa: A002 (the base class's name)
        pass


@contextmanager
def serve(folder: Path) -> Iterator[str]:
    """A static web server of `folder` on 127.0.0.1 (a free port) in a thread: its base URL."""
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(QuietHandler, directory=str(folder)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/"
    finally:
        server.shutdown()
        server.server_close()


def pages(site: Path) -> list[str]:
    """The site's pages (not the theme's template fragments in _static/)."""
    return sorted(p.relative_to(site).as_posix() for p in site.rglob("*.html") if "_static" not in p.parts)


def visit(driver, base: str, page: str) -> Visit:
    """Open `page` and let it settle; what it logged and shows."""
    driver.get(base + page)
    settled = driver.execute_async_script(SETTLE)
    seen = driver.execute_script(INSPECT)
    result = Visit(
        page,
        links=seen["links"],
        nav=[link.split("#")[0].removeprefix(base) for link in seen["nav"]],
        broken=seen["broken"],
        pictures=seen["pictures"],
        gifs=seen["gifs"],
        math=seen["math"],
        mathjax=seen["mathjax"],
    )
    result.errors = [entry["message"] for entry in driver.get_log("browser") if entry["level"] == "SEVERE"]
    if not settled:
        result.errors.append("MathJax failed to typeset the page")
    result.raw_math = sorted({m.group(0) for m in RAW_MATH.finditer(seen["text"])})
    return result


def broken_links(visits: list[Visit], base: str) -> list[str]:
    """'page: link (why)' for each link into the site that is not HTTP 200, or whose #anchor is not on its page."""
    problems, bodies = [], {}
    for seen in visits:
        for link in seen.links:
            if not link.startswith(base):
                continue
            url, _, anchor = link.partition("#")
            if url not in bodies:
                try:
                    with urllib.request.urlopen(url, timeout=10) as response:
                        bodies[url] = (response.status, response.read().decode("utf-8", "replace"))
                except urllib.error.HTTPError as error:
                    bodies[url] = (error.code, "")
            status, body = bodies[url]
            if status != 200:
                problems.append(f"{seen.page}: {link[len(base) :]} (HTTP {status})")
            elif anchor and not re.search(rf"""\bid=["']{re.escape(anchor)}["']""", body):
                problems.append(f"{seen.page}: {link[len(base) :]} (no #{anchor} on that page)")
    return problems


def expected_pictures(page: str) -> int | None:
    """How many pictures the executed notebook behind `page` has among its outputs (None: not a notebook's page)."""
    source = STAGED_NOTEBOOKS / f"{Path(page).stem}.ipynb"
    if not page.startswith("notebooks/") or not source.exists():
        return None
    nb = nbformat.read(source, as_version=4)
    outputs = [o for cell in nb.cells for o in cell.get("outputs", [])]
    pictures = sum(1 for o in outputs if any(kind in o.get("data", {}) for kind in PICTURES))
    return pictures + sum("".join(o.get("data", {}).get("text/html", "")).count("<img") for o in outputs)


# ------------------------------------------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def driver():
    """Headless Chromium (Debian's) under Selenium, with its console log kept and no host but 127.0.0.1."""
    pytest.importorskip("selenium", reason="Selenium is not installed: pip install -r docs/site-requirements.txt")
    if not (Path(CHROMIUM).exists() and Path(CHROMEDRIVER).exists()):
        pytest.skip(
            "Debian's chromium and chromium-driver are not installed: apt-get install -y chromium chromium-driver"
        )
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for argument in (
        "--headless=new",
        "--no-sandbox",
        "--disable-dev-shm-usage",
        "--window-size=1280,1400",
        "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
    ):
        options.add_argument(argument)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    browser = webdriver.Chrome(options=options, service=Service(executable_path=CHROMEDRIVER))
    browser.set_script_timeout(60)
    yield browser
    browser.quit()


@pytest.fixture(scope="module")
def site() -> Path:
    if not (SITE / "index.html").exists():
        pytest.skip("the site is not built: make site (or make test-site, which builds it and runs this file)")
    return SITE


@pytest.fixture(scope="module")
def base(site) -> Iterator[str]:
    with serve(site) as url:
        yield url


@pytest.fixture(scope="module")
def visits(driver, site, base) -> list[Visit]:
    return [visit(driver, base, page) for page in pages(site)]


# ---------------------------------------------------------------------------------------------------------- tests
def test_no_page_loads_anything_from_another_host(site):
    """Scripts, stylesheets, fonts and images all come from the site itself (MathJax too): it works offline."""
    found = []
    for path in sorted(site.rglob("*.html")):
        text = path.read_text(encoding="utf-8")
        tags = re.findall(r"<(?:script|img|link|source|iframe)\b[^>]*>", text)
        for tag in tags:
            if tag.startswith("<link") and not re.search(r"""rel=["']?(stylesheet|preload|icon|modulepreload)""", tag):
                continue  # a <link rel="search"> and the like load nothing
            for url in re.findall(r"""\b(?:src|href)=["']([^"']+)""", tag):
                if EXTERNAL.match(url):
                    found.append(f"{path.relative_to(site)}: {tag}")
    for path in sorted(site.rglob("*.css")):
        for url in re.findall(r"""(?:url\(|@import\s+)["']?([^"')\s]+)""", path.read_text(encoding="utf-8")):
            if EXTERNAL.match(url):
                found.append(f"{path.relative_to(site)}: {url}")
    assert not found, "loaded from another host:\n" + "\n".join(found)


def test_every_page_loads_without_console_errors(visits):
    assert len(visits) > 3
    errors = [f"{v.page}: {e}" for v in visits for e in v.errors]
    assert not errors, "console errors:\n" + "\n".join(errors)


def test_every_page_lists_every_notebook_in_course_order(visits):
    """The sidebar of each page links to every notebook, 00 first, whichever notebooks the site was built with."""
    notebooks = sorted(v.page for v in visits if v.page.startswith("notebooks/"))
    assert notebooks, "the site has no notebook"
    wrong = [
        f"{v.page}: {listed}"
        for v in visits
        if (listed := [link for link in v.nav if link.startswith("notebooks/")]) != notebooks
    ]
    assert not wrong, f"the navigation should list {notebooks}, but lists:\n" + "\n".join(wrong)


def test_every_picture_and_animation_loads(visits):
    broken = [f"{v.page}: {src}" for v in visits for src in v.broken]
    assert not broken, "images that did not load:\n" + "\n".join(broken)
    missing = [
        f"{v.page}: shows {v.pictures} of the notebook's {want} pictures"
        for v in visits
        if (want := expected_pictures(v.page)) is not None and v.pictures != want
    ]
    assert not missing, "pictures of the notebooks' outputs missing from their pages:\n" + "\n".join(missing)
    assert sum(v.pictures for v in visits) > 0 and any(v.gifs for v in visits), "no plot or no animation anywhere"


def test_every_internal_link_resolves(visits, base):
    assert sum(len(v.links) for v in visits) > 0
    problems = broken_links(visits, base)
    assert not problems, "links that do not resolve:\n" + "\n".join(problems)


def test_math_is_typeset(visits):
    raw = [f"{v.page}: {', '.join(v.raw_math)}" for v in visits if v.raw_math]
    assert not raw, "TeX left untypeset in the page text:\n" + "\n".join(raw)
    assert any(v.math for v in visits), "no page has typeset math"
    untypeset = [v.page for v in visits if v.mathjax and not v.math]
    assert not untypeset, f"MathJax loaded but typeset nothing: {untypeset}"


def test_search_box_finds_replay_buffer(driver, base):
    """Type into the search box of the home page, as a reader would; the results must list notebook 02."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get(base + "index.html")
    button = next(b for b in driver.find_elements(By.CSS_SELECTOR, "button.search-button__button") if b.is_displayed())
    button.click()
    box = WebDriverWait(driver, 10).until(
        lambda d: next((i for i in d.find_elements(By.CSS_SELECTOR, "input[name=q]") if i.is_displayed()), None)
    )
    box.send_keys("replay buffer", Keys.ENTER)
    WebDriverWait(driver, 30).until(lambda d: d.find_elements(By.CSS_SELECTOR, "#search-results ul.search li a"))
    hits = [a.get_attribute("href") for a in driver.find_elements(By.CSS_SELECTOR, "#search-results ul.search li a")]
    assert any("02_replay_buffer" in href for href in hits), f"the search for 'replay buffer' found only {hits}"


def test_screenshots_of_three_pages(driver, base, visits):
    """build/site-screens/: the home page, a notebook with math and pictures (at its first one), the instructors'."""
    notebooks = [v for v in visits if v.page.startswith("notebooks/") and v.math and v.pictures]
    assert notebooks, "no notebook page with both math and pictures"
    notebook = max(notebooks, key=lambda v: v.pictures).page
    SCREENS.mkdir(parents=True, exist_ok=True)
    shots = {"home": "index.html", "notebook": notebook, "instructors": "instructors.html"}
    for name, page in [(n, p) for n, p in shots.items() if (SITE / p).exists()]:  # the student edition: no instructors
        driver.get(base + page)
        driver.execute_async_script(SETTLE)
        if name == "notebook":
            driver.execute_script('document.querySelector(".cell_output img").scrollIntoView({block: "center"})')
        path = SCREENS / f"{name}.png"
        assert driver.save_screenshot(str(path)) and path.stat().st_size > 10_000, f"no screenshot of {page}"


def test_the_checks_catch_a_broken_page(driver, tmp_path):
    """The checks above can fail: a page with a missing image, a dead link, raw TeX and a console error."""
    (tmp_path / "index.html").write_text(
        "<html><body><main><p>Bellman: $Q(s, a) = r + \\gamma Q(s', a')$ and \\frac{1}{2}.</p>"
        '<img src="missing.png"><a href="nowhere.html">dead</a><a href="index.html#nothing">anchor</a>'
        '<script>console.error("broken on purpose")</script></main></body></html>'
    )
    with serve(tmp_path) as url:
        seen = visit(driver, url, "index.html")
        links = broken_links([seen], url)
    assert seen.broken == ["missing.png"]
    assert any("broken on purpose" in e for e in seen.errors) and any("missing.png" in e for e in seen.errors)
    assert links == ["index.html: nowhere.html (HTTP 404)", "index.html: index.html#nothing (no #nothing on that page)"]
    assert "\\frac" in seen.raw_math and any(m.startswith("$Q(s, a)") for m in seen.raw_math)

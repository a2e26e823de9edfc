"""Real-browser fixtures: one `xcski serve` on a free port with a temp database (shared by the browser
tests; each makes its own athletes), Debian's Chromium driven by Playwright, and an HTTP client signed
in as the admin to check what the page claims."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from ..support import REPO, LiveServer, live_server, login

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
ARTIFACTS = REPO / "tests" / "artifacts"
LAPTOP = {"width": 1366, "height": 820}
TABLET = {"width": 800, "height": 1280}  # a 10" tablet held upright (CSS pixels)


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    with live_server(tmp_path_factory.mktemp("browser-data"), XCSKI_WORKERS="1") as srv:
        yield srv


@pytest.fixture(scope="session")
def api(server: LiveServer) -> Iterator[tuple[httpx.Client, dict[str, str]]]:
    with httpx.Client(base_url=server.url, timeout=30) as client:
        yield client, login(client)


@pytest.fixture(scope="session")
def browser() -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} missing: run `bash scripts/test-system-deps.sh` first")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


class PageErrors:
    """Uncaught script errors of a page: a test fails on any of them."""

    def __init__(self) -> None:
        self.errors: list[str] = []

    def __call__(self, err: Any) -> None:
        self.errors.append(str(err))


@pytest.fixture()
def new_page(browser: Any, server: LiveServer) -> Iterator[Any]:
    contexts = []

    def make(viewport: dict[str, int] = LAPTOP) -> Any:
        ctx = browser.new_context(viewport=viewport, accept_downloads=True, base_url=server.url)
        ctx.set_default_timeout(20_000)
        ctx.set_default_navigation_timeout(90_000)  # a shared, loaded machine: plotly.js is 4 MB
        contexts.append(ctx)
        page = ctx.new_page()
        page.script_errors = PageErrors()
        page.on("pageerror", page.script_errors)
        # Offline by design (ski tunnel): every request must go to our own server, none to a CDN or font host.
        # What the page did, printed when a step fails (a reviewer can follow the flow).
        page.trail = []
        page.on("response", lambda r: page.trail.append(f"{r.status} {r.request.method} {r.url}"))
        page.on("framenavigated", lambda f: page.trail.append(f"navigated {f.url}"))
        page.on("console", lambda m: page.trail.append(f"console {m.type}: {m.text}"))
        page.foreign_requests = []
        page.on(
            "request",
            lambda req: None
            if req.url.startswith((server.url, "blob:", "data:"))
            else page.foreign_requests.append(req.url),
        )
        return page

    yield make
    for ctx in contexts:
        for page in ctx.pages:
            assert page.script_errors.errors == [], page.script_errors.errors
            assert page.foreign_requests == [], page.foreign_requests
        ctx.close()


def shot(page: Any, name: str) -> None:
    """Full-page screenshot for the reviewer (tests/artifacts/ is git-ignored)."""
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / f"{name}.png"), full_page=True)


def sign_in(page: Any, email: str, password: str) -> None:
    page.goto("/")
    page.get_by_label("Email").fill(email)
    page.get_by_label("Password").fill(password)
    page.get_by_role("button", name="Sign in").click()
    # Password hashing is deliberately slow and the machine is shared: allow a busy minute.
    try:
        page.locator("#athlete-search").wait_for(timeout=60_000)
    except Exception:
        shot(page, "failed-sign-in")
        print("\n".join(page.trail[-40:]))
        raise


UNLABELLED = """() => Array.from(
        document.querySelectorAll('main input, main select, main textarea, dialog input'))
    .filter((el) => el.type !== 'hidden' && el.labels.length === 0 && !el.getAttribute('aria-label'))
    .map((el) => el.outerHTML.slice(0, 120))"""


def assert_labelled(page: Any) -> None:
    """Every form control on the page has a label a screen reader announces."""
    assert page.evaluate(UNLABELLED) == []

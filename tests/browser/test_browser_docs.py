"""The API docs (/docs, /redoc) and the app in a real Chromium under the server's
Content-Security-Policy: they draw with nothing fetched from outside (the new_page fixture fails on
any foreign request or script error) and the browser reports no CSP violation."""

from __future__ import annotations

from typing import Any

import pytest

from ..support import ADMIN_EMAIL, ADMIN_PASSWORD
from .conftest import shot, sign_in

pytestmark = pytest.mark.browser


def _csp_violations(page: Any) -> list[str]:
    return [line for line in page.trail if "Content Security Policy" in line or "Refused to" in line]


def test_swagger_ui_draws_every_route_offline(new_page: Any) -> None:
    page = new_page()
    page.goto("/docs")
    page.locator(".swagger-ui .opblock").first.wait_for(timeout=60_000)
    assert page.locator(".swagger-ui .opblock").count() >= 40
    assert "XC Ski Lab API" in page.locator(".swagger-ui .title").inner_text()
    # Opening an operation shows the documented error body.
    page.locator(".opblock-summary-path", has_text="/api/v1/athletes").first.click()
    page.get_by_text("ErrorOut").first.wait_for()
    shot(page, "docs-swagger")
    assert _csp_violations(page) == []


def test_redoc_draws_offline(new_page: Any) -> None:
    page = new_page()
    page.goto("/redoc")
    page.locator("h1", has_text="XC Ski Lab API").wait_for(timeout=60_000)
    page.get_by_text("List athletes (search by name; the archive apart)").first.wait_for(state="attached")
    assert page.locator("img[alt='redocly logo']").count() == 0  # its CDN logo is not even tried
    shot(page, "docs-redoc")
    assert _csp_violations(page) == []


def test_the_app_runs_under_its_policy(new_page: Any) -> None:
    page = new_page()
    sign_in(page, ADMIN_EMAIL, ADMIN_PASSWORD)
    assert _csp_violations(page) == []

"""Browser-side hardening: the headers every answer carries, and the HTML of the offline API docs.

The app's pages load scripts only from this server (no inline script: a name or note that ever got
into the page as markup could not run), talk only to this server (``connect-src 'self'``) and may not
be framed by another site (clickjacking). Styles may be inline: plotly.js, Swagger UI and ReDoc
inject ``<style>`` elements and ``style`` attributes as they draw, and a style cannot run code.
"""

from __future__ import annotations

import base64
import hashlib
import re
from functools import lru_cache
from pathlib import Path

import fastapi_offline
from starlette.types import ASGIApp, Message, Receive, Scope, Send


def content_security_policy(script_src: str = "'self'") -> str:
    return "; ".join(
        (
            "default-src 'self'",
            f"script-src {script_src}",
            "style-src 'self' 'unsafe-inline'",
            "img-src 'self' data: blob:",  # plotly's "download as png", Swagger UI's icons
            "font-src 'self' data:",
            "connect-src 'self'",
            "worker-src 'self' blob:",  # ReDoc's search index runs in a worker made from a blob
            "object-src 'none'",
            "base-uri 'none'",
            "form-action 'self'",
            "frame-ancestors 'none'",
        )
    )


CSP = content_security_policy()

# Sent with every answer unless the handler set the header itself (the HTML report sets its own CSP).
HEADERS: tuple[tuple[bytes, bytes], ...] = (
    (b"content-security-policy", CSP.encode()),
    (b"x-content-type-options", b"nosniff"),
    (b"x-frame-options", b"DENY"),  # for browsers that predate frame-ancestors
    (b"referrer-policy", b"no-referrer"),  # URLs carry ids of athletes and sessions
)


class SecurityHeaders:
    """Adds HEADERS to every HTTP answer, as plain ASGI middleware (see api.app.RequestLog for why
    not BaseHTTPMiddleware)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = list(message.get("headers", []))
                present = {name.lower() for name, _ in headers}
                headers.extend(h for h in HEADERS if h[0] not in present)
                message = {**message, "headers": headers}
            await send(message)

        await self.app(scope, receive, send_with_headers)


_INLINE_SCRIPT = re.compile(r"<script>(.*?)</script>", re.DOTALL)


def policy_for_inline_scripts(html: str, *extra_hashes: str) -> str:
    """The CSP of a self-contained page (the session report, which must work when saved to disk):
    only its own inline scripts, named by their SHA-256, may run; anything injected may not.
    ``extra_hashes`` name scripts the page unpacks itself (the report's compressed plotly.js)."""
    hashes = " ".join(
        [
            "'sha256-" + base64.b64encode(hashlib.sha256(m.group(1).encode()).digest()).decode() + "'"
            for m in _INLINE_SCRIPT.finditer(html)
        ]
        + list(extra_hashes)
    )
    return content_security_policy(hashes or "'none'")


# Swagger UI and ReDoc from the installed fastapi-offline package (MIT; it bundles swagger-ui-dist 5
# and redoc 2), so /docs and /redoc work with no internet: no CDN, no Google Fonts.
DOCS_VENDOR_DIR = Path(fastapi_offline.__file__).resolve().parent / "static"
DOCS_OWN_DIR = Path(__file__).resolve().parent / "docs_static"  # swagger-init.js: no inline script
DOCS_ASSETS = "/docs-assets"


# ReDoc's sidebar shows a "by Redocly" logo that it loads from their CDN; offline (and under the CSP)
# that is a failed request on every visit. An image that cannot load is dropped by ReDoc itself
# (its onError), so the bundle is served with the address replaced by an empty data: URL.
REDOC_BUNDLE = "redoc.standalone.js"
_REDOC_LOGO = b"https://cdn.redoc.ly/redoc/logo-mini.svg"


@lru_cache(maxsize=1)
def redoc_bundle() -> bytes:
    return (DOCS_VENDOR_DIR / REDOC_BUNDLE).read_bytes().replace(_REDOC_LOGO, b"data:,")


def swagger_ui_html(title: str) -> str:
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{title} — Swagger UI</title>
<link rel="stylesheet" href="{DOCS_ASSETS}/vendor/swagger-ui.css">
<link rel="icon" href="{DOCS_ASSETS}/vendor/favicon.png">
</head><body><div id="swagger-ui"></div>
<script src="{DOCS_ASSETS}/vendor/swagger-ui-bundle.js"></script>
<script src="{DOCS_ASSETS}/swagger-init.js"></script>
</body></html>
"""


def redoc_html(title: str) -> str:
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{title} — ReDoc</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<link rel="icon" href="{DOCS_ASSETS}/vendor/favicon.png">
<style>body{{margin:0;padding:0}}</style>
</head><body><redoc spec-url="/openapi.json"></redoc>
<script src="{DOCS_ASSETS}/vendor/redoc.standalone.js"></script>
</body></html>
"""

"""The FastAPI application: routers, error handlers, request log, frontend and plotly.js."""

from __future__ import annotations

import gc
import logging
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

import anyio.to_thread
import plotly
from fastapi import FastAPI
from fastapi.responses import FileResponse, HTMLResponse, Response
from fastapi.staticfiles import StaticFiles
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from xcski import __version__
from xcski.api import balance, errors, security
from xcski.api.routers import athletes, auth, baselines, compare, jobs, previews, results, sessions, trials
from xcski.api.schemas import Health
from xcski.jobs.dispatcher import SingleDispatcher, StopFlag
from xcski.jobs.executors import make_executor, one_blas_thread
from xcski.settings import Settings, load_settings
from xcski.store import accounts

log = logging.getLogger("xcski.request")
FRONTEND_DIR = Path(__file__).resolve().parents[3] / "frontend"
PLOTLY_JS = Path(plotly.__file__).resolve().parent / "package_data" / "plotly.min.js"


class RequestLog:
    """Logs method, path, status and duration of every request, as plain ASGI middleware.

    Not ``@app.middleware("http")``: Starlette's BaseHTTPMiddleware runs the rest of the app in a
    separate task with memory streams between them, which cost more than some whole handlers.
    """

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        start = time.perf_counter()
        status = 500

        async def send_status(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
                if balance.shed_one():  # this process holds more than its share of connections
                    message = {**message, "headers": [*message.get("headers", []), (b"connection", b"close")]}
            await send(message)

        try:
            await self.app(scope, receive, send_status)
        finally:
            if log.isEnabledFor(logging.INFO):
                log.info(
                    "%s %s %d %.1fms",
                    scope["method"],
                    scope["path"],
                    status,
                    (time.perf_counter() - start) * 1000,
                )


# Fewer, larger young collections: with 50 requests in flight, the default threshold of 700 new
# objects promoted every request's objects to the old generations while still alive, which then
# filled up and triggered a full collection every ~3 s.
GC_THRESHOLDS = (50_000, 20, 20)


def _freeze_startup_heap() -> None:
    """Move everything alive after start-up out of the garbage collector's sight.

    The process holds millions of long-lived objects (numpy, scipy, numba, plotly's validators,
    SQLAlchemy's mappers) that never become garbage, yet every full collection walks them all:
    measured under benchmarks/api_load.py, 11 gen-2 collections of up to 145 ms each, during which
    no request is answered (the p99 tail). The modules handlers import lazily are imported first,
    so they are frozen too. Objects created later are collected as usual.
    """
    import xcski.engines.dtw  # noqa: F401 - imported for the freeze
    import xcski.engines.technique  # noqa: F401
    import xcski.figures.dtw  # noqa: F401

    gc.collect()
    gc.freeze()
    gc.set_threshold(*GC_THRESHOLDS)


def create_app(settings: Settings | None = None, start_dispatcher: bool = True) -> FastAPI:
    settings = settings or load_settings()
    settings.ensure_dirs()
    one_blas_thread()  # the what-if re-runs' small solves; requests run side by side instead
    # Logout or revocation in one web process reaches the token caches of the others at once.
    accounts.share_principal_changes(settings.data_dir / "principals.epoch")
    # Set when the server is told to stop (commands.server sets it from its signal handler; the
    # lifespan's end sets it under any other ASGI server): the dispatcher gives its running jobs
    # back uncounted at once, and event streams end, so the shutdown does not wait for them.
    stopping = StopFlag()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        # Threads for sync handlers (XCSKI_REQUEST_THREADS, anyio's default is 40). The handlers are
        # CPU-bound Python under one GIL: many runnable threads take turns at random (the GIL is not
        # fair) and slow the event loop's own hand-overs, while a few keep the core busy and let
        # waiting requests queue in order (anyio's limiter is FIFO). api_load, 50 clients: 2-3
        # threads 520 req/s p99 160 ms, 4 threads 504/162, 8 threads 498/179. More than one, so a
        # handler waiting on SQLite's write lock does not stall the rest.
        anyio.to_thread.current_default_thread_limiter().total_tokens = settings.request_threads
        if start_dispatcher:
            # One dispatcher per data folder, whichever of the web processes gets the lock.
            dispatcher = SingleDispatcher(settings, lambda: make_executor(settings), stopping=stopping)
            dispatcher.start()
            app.state.dispatcher = dispatcher
        _freeze_startup_heap()
        try:
            yield
        finally:
            stopping.set()
            if start_dispatcher:
                app.state.dispatcher.stop()

    app = FastAPI(
        title="XC Ski Lab API",
        version=__version__,
        description=(
            "REST API of XC Ski Lab. Authenticate with `Authorization: Bearer <token>`: a token from "
            "`POST /api/v1/auth/login`, or a personal API token from `POST /api/v1/tokens`. "
            "Every 4xx answer is JSON `{detail, code}` (ErrorOut; a 422 adds `errors`). "
            "SI units inside, degrees only where a field says so."
        ),
        lifespan=lifespan,
        docs_url=None,  # served below from installed assets, not from a CDN
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.stopping = stopping
    errors.install(app)
    errors.document_error_bodies(app)

    app.add_middleware(security.SecurityHeaders)
    app.add_middleware(RequestLog)

    @app.get(
        "/api/v1/health",
        response_model=Health,
        tags=["health"],
        summary="Liveness (no token needed)",
        responses=errors.RESPONSES,
    )
    async def health() -> Health:  # no I/O: answered on the event loop
        url = settings.database_url
        return Health(
            status="ok",
            version=__version__,
            database=url.split(":", 1)[0],
            executor="dask" if settings.dask_scheduler else "local-process-pool",
        )

    for module in (auth, athletes, sessions, trials, previews, jobs, results, baselines, compare):
        app.include_router(module.router, responses=errors.RESPONSES)

    @app.get("/vendor/plotly.min.js", include_in_schema=False)
    def plotly_js() -> FileResponse:
        # Served from the installed plotly package so figure JSON and plotly.js always match, offline.
        return FileResponse(
            PLOTLY_JS, media_type="application/javascript", headers={"Cache-Control": "public, max-age=86400"}
        )

    @app.get("/docs", include_in_schema=False)
    async def swagger_ui() -> HTMLResponse:
        return HTMLResponse(security.swagger_ui_html(app.title))

    @app.get("/redoc", include_in_schema=False)
    async def redoc() -> HTMLResponse:
        return HTMLResponse(security.redoc_html(app.title))

    @app.get(f"{security.DOCS_ASSETS}/vendor/{security.REDOC_BUNDLE}", include_in_schema=False)
    def redoc_js() -> Response:  # before the mount below, which serves the other assets as they are
        return Response(
            security.redoc_bundle(),
            media_type="text/javascript",
            headers={"Cache-Control": "public, max-age=86400"},
        )

    app.mount(
        f"{security.DOCS_ASSETS}/vendor", StaticFiles(directory=security.DOCS_VENDOR_DIR), name="docs-vendor"
    )
    app.mount(security.DOCS_ASSETS, StaticFiles(directory=security.DOCS_OWN_DIR), name="docs-own")

    if FRONTEND_DIR.is_dir():
        app.mount("/", StaticFiles(directory=FRONTEND_DIR, html=True), name="frontend")
    else:

        @app.get("/", include_in_schema=False)
        def no_frontend() -> Response:
            return Response("XC Ski Lab API: see /docs", media_type="text/plain")

    return app

"""The FastAPI application: routers, error handlers, request log, frontend and plotly.js."""

from __future__ import annotations

import logging
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

import plotly
from fastapi import FastAPI, Request
from fastapi.responses import FileResponse, Response
from fastapi.staticfiles import StaticFiles

from xcski import __version__
from xcski.api import errors
from xcski.api.routers import athletes, auth, jobs, trials
from xcski.api.schemas import Health
from xcski.jobs.dispatcher import Dispatcher
from xcski.jobs.executors import make_executor
from xcski.settings import Settings, load_settings

log = logging.getLogger("xcski.request")
FRONTEND_DIR = Path(__file__).resolve().parents[3] / "frontend"
PLOTLY_JS = Path(plotly.__file__).resolve().parent / "package_data" / "plotly.min.js"


def create_app(settings: Settings | None = None, start_dispatcher: bool = True) -> FastAPI:
    settings = settings or load_settings()
    settings.ensure_dirs()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        if start_dispatcher:
            dispatcher = Dispatcher(settings, lambda: make_executor(settings))
            dispatcher.start()
            app.state.dispatcher = dispatcher
        try:
            yield
        finally:
            if start_dispatcher:
                app.state.dispatcher.stop()

    app = FastAPI(
        title="XC Ski Lab API",
        version=__version__,
        description=(
            "REST API of XC Ski Lab. Authenticate with `Authorization: Bearer <token>`: a token from "
            "`POST /api/v1/auth/login`, or a personal API token from `POST /api/v1/tokens`. "
            "Errors are JSON `{detail, code}`. SI units inside, degrees only where a field says so."
        ),
        lifespan=lifespan,
    )
    app.state.settings = settings
    errors.install(app)

    @app.middleware("http")
    async def request_log(request: Request, call_next):  # type: ignore[no-untyped-def]
        start = time.perf_counter()
        status = 500
        try:
            response = await call_next(request)
            status = response.status_code
            return response
        finally:
            log.info(
                "%s %s %d %.1fms",
                request.method,
                request.url.path,
                status,
                (time.perf_counter() - start) * 1000,
            )

    @app.get("/api/v1/health", response_model=Health, tags=["health"], summary="Liveness (no token needed)")
    def health() -> Health:
        url = settings.database_url
        return Health(
            status="ok",
            version=__version__,
            database=url.split(":", 1)[0],
            executor="dask" if settings.dask_scheduler else "local-process-pool",
        )

    for router in (auth.router, athletes.router, trials.router, jobs.router):
        app.include_router(router)
    for extra in ("xcski.api.routers.results", "xcski.api.routers.baselines"):
        try:
            module = __import__(extra, fromlist=["router"])
        except ModuleNotFoundError as exc:
            if exc.name != extra:
                raise
            continue
        app.include_router(module.router)

    @app.get("/vendor/plotly.min.js", include_in_schema=False)
    def plotly_js() -> FileResponse:
        # Served from the installed plotly package so figure JSON and plotly.js always match, offline.
        return FileResponse(
            PLOTLY_JS, media_type="application/javascript", headers={"Cache-Control": "public, max-age=86400"}
        )

    if FRONTEND_DIR.is_dir():
        app.mount("/", StaticFiles(directory=FRONTEND_DIR, html=True), name="frontend")
    else:

        @app.get("/", include_in_schema=False)
        def no_frontend() -> Response:
            return Response("XC Ski Lab API: see /docs", media_type="text/plain")

    return app

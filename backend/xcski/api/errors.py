"""Every error body is JSON `{"detail": ..., "code": ...}`; no stack trace ever reaches a client."""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from xcski.api.schemas import ErrorOut
from xcski.store.db import WriterBusy

log = logging.getLogger("xcski.api")

_CODES = {
    400: "bad_request",
    401: "unauthorized",
    403: "forbidden",
    404: "not_found",
    405: "method_not_allowed",
    409: "conflict",
    410: "gone",
    413: "too_large",
    415: "unsupported_media_type",
    422: "invalid",
    429: "too_many_requests",
    503: "unavailable",
}


class ApiError(Exception):
    def __init__(
        self,
        status: int,
        detail: str,
        code: str | None = None,
        headers: dict[str, str] | None = None,
        extra: dict[str, object] | None = None,
    ) -> None:
        super().__init__(detail)
        self.status, self.detail = status, detail
        self.code = code or _CODES.get(status, "error")
        self.headers = headers
        self.extra = extra or {}  # more machine-readable fields of the body (e.g. "options")


def read_error_answer(exc: Exception, path: str, filename: str) -> ApiError:
    """An importer's refusal as a 422. The message names the coach's file, not the temp path; a file
    that only lacks options answers ``{"code": "import_options_needed", "options": [...]}`` listing
    every missing option with its choices and a labelled guess (issue #18)."""
    detail = str(exc).replace(path, filename)
    options = getattr(exc, "options", None)
    if options:
        return ApiError(422, detail, code="import_options_needed", extra={"options": options})
    return ApiError(422, detail, code="unreadable_file")


# Documented on every operation (app.py): the one body every 4xx has. Its "4XX" entry also stops
# FastAPI from adding its own 422 schema (`detail: [...]`), which is not what errors.install sends.
RESPONSES: dict[int | str, dict[str, Any]] = {
    422: {"model": ErrorOut, "description": "A field was refused: `detail` names it, `errors` lists all"},
    "4XX": {"model": ErrorOut, "description": "Refused: `detail` says why in a sentence, `code` in a word"},
}


def document_error_bodies(app: FastAPI) -> None:
    """Every documented 4xx of the OpenAPI, including those a route names with only a description
    (the upload's 413 and importer 422), says its body is ErrorOut."""
    build = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            schema = build()
            ref = {"$ref": "#/components/schemas/ErrorOut"}
            for operations in schema.get("paths", {}).values():
                for operation in operations.values():
                    for status, response in operation.get("responses", {}).items():
                        if str(status).startswith("4"):
                            response["content"] = {"application/json": {"schema": ref}}
            app.openapi_schema = schema
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]  # FastAPI documents replacing openapi() this way


def not_found(what: str) -> ApiError:
    return ApiError(404, f"{what} not found")


def _body(detail: object, code: str, **extra: object) -> dict[str, object]:
    return {"detail": detail, "code": code, **extra}


def install(app: FastAPI) -> None:
    @app.exception_handler(ApiError)
    async def _api_error(_: Request, exc: ApiError) -> JSONResponse:
        return JSONResponse(
            _body(exc.detail, exc.code, **exc.extra), status_code=exc.status, headers=exc.headers
        )

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(_: Request, exc: StarletteHTTPException) -> JSONResponse:
        code = _CODES.get(exc.status_code, "error")
        return JSONResponse(
            _body(exc.detail, code), status_code=exc.status_code, headers=getattr(exc, "headers", None)
        )

    @app.exception_handler(RequestValidationError)
    async def _validation(_: Request, exc: RequestValidationError) -> JSONResponse:
        errors = [
            {"loc": [str(p) for p in e.get("loc", ())], "msg": str(e.get("msg", "")), "type": e.get("type")}
            for e in exc.errors()
        ]
        first = errors[0] if errors else {"loc": [], "msg": "invalid request"}
        where = ".".join(first["loc"][1:] if len(first["loc"]) > 1 else first["loc"])
        detail = f"{where}: {first['msg']}" if where else str(first["msg"])
        return JSONResponse(_body(detail, "invalid", errors=errors), status_code=422)

    @app.exception_handler(WriterBusy)
    async def _writer_busy(request: Request, exc: WriterBusy) -> JSONResponse:
        log.warning("writer lock not free in time on %s %s", request.method, request.url.path)
        return JSONResponse(
            _body("the server is busy with other changes; try again in a moment", "busy"),
            status_code=503,
            headers={"Retry-After": "2"},
        )

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
        log.exception("unhandled error on %s %s", request.method, request.url.path)
        return JSONResponse(
            _body("internal error; the incident was logged", "internal_error"), status_code=500
        )

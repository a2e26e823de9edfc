"""Recordings: streamed upload (parsed by the importers at once), listing, download, delete."""

from __future__ import annotations

import json
from typing import Any

from fastapi import APIRouter, Depends, Request, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse, JSONResponse
from python_multipart.exceptions import MultipartParseError
from sqlalchemy import select
from sqlalchemy.orm import Session
from starlette.requests import ClientDisconnect

from xcski import io as readers
from xcski.api.deps import Principal, current_principal, get_db, writer
from xcski.api.errors import ApiError, read_error_answer
from xcski.api.multipart import read_upload
from xcski.api.schemas import TrialOut, TrialPatch
from xcski.api.scoping import session_of, trial_of
from xcski.jobs.inputs import IMPORT_OPTIONS_KEY
from xcski.store.files import UploadTooLarge, commit_upload
from xcski.store.ingest import jobs_only_about, remove_unreferenced, result_files
from xcski.store.models import Trial

router = APIRouter(prefix="/api/v1", tags=["recordings"])


def _parse(path: str, kind: str | None, options: dict[str, Any], filename: str) -> tuple[str, dict[str, Any]]:
    """Run the importer on the received file; a rejected file raises ApiError 422 with its message."""
    try:
        recording = readers.load(path, kind=kind, **options)
    except readers.ReadError as exc:
        # The importer names the temp path; the coach knows the file by its own name.
        raise read_error_answer(exc, path, filename) from exc
    except TypeError as exc:  # an option the importer does not take
        raise ApiError(422, f"{filename}: unsupported import option ({exc})", code="invalid_option") from exc
    meta = recording.summary()
    if options:  # jobs re-read the file later with the same options (units, rate, calibration)
        meta[IMPORT_OPTIONS_KEY] = options
    return recording.kind, meta


@router.post(
    "/sessions/{session_id}/trials",
    response_model=TrialOut,
    status_code=201,
    summary="Upload one recording (multipart field 'file'; optional 'kind', 'label', 'options')",
    responses={
        200: {"description": "the same file was already in this session"},
        413: {"description": "over XCSKI_MAX_UPLOAD_MB"},
        422: {"description": "the importer rejected the file"},
    },
)
async def upload_trial(
    session_id: int,
    request: Request,
    principal: Principal = Depends(writer),
    db: Session = Depends(get_db, scope="function"),
) -> Response:
    session = session_of(db, principal, session_id)
    settings = request.app.state.settings
    db.commit()  # release the read transaction while bytes stream in (SQLite readers block writers)
    try:
        form = await read_upload(request, settings.tmp_dir, settings.max_upload_bytes)
    except UploadTooLarge as exc:
        raise ApiError(
            413, f"the file is larger than the limit of {exc.limit_bytes // (1024 * 1024)} MB"
        ) from exc
    except MultipartParseError as exc:
        raise ApiError(400, f"the upload is not valid multipart/form-data: {exc}") from exc
    except ClientDisconnect:
        return Response(status_code=400)
    incoming, filename = form.file, form.filename or "upload"
    assert incoming is not None
    try:
        existing = db.scalar(
            select(Trial).where(Trial.session_id == session.id, Trial.sha256 == incoming.sha256)
        )
        if existing is not None:
            incoming.discard()
            return JSONResponse(TrialOut.model_validate(existing).model_dump(mode="json"), status_code=200)
        try:
            options = json.loads(form.fields.get("options") or "{}")
        except json.JSONDecodeError as exc:
            raise ApiError(422, f"'options' must be a JSON object: {exc}") from exc
        if not isinstance(options, dict):
            raise ApiError(422, "'options' must be a JSON object")
        kind_hint = form.fields.get("kind") or None
        kind, meta = await run_in_threadpool(_parse, str(incoming.path), kind_hint, options, filename)
        key = commit_upload(incoming, settings.uploads_dir)
        trial = Trial(
            session_id=session.id,
            kind=kind,
            original_name=filename,
            sha256=incoming.sha256,
            size_bytes=incoming.size,
            meta=meta,
            storage_key=key,
            label=(form.fields.get("label") or "")[:200],
        )
        db.add(trial)
        try:
            db.commit()
        except Exception:
            db.rollback()
            remove_unreferenced(db, settings, [key])
            raise
        return JSONResponse(TrialOut.model_validate(trial).model_dump(mode="json"), status_code=201)
    finally:
        incoming.discard()  # no-op once committed (the temp file was renamed away)


@router.get("/sessions/{session_id}/trials", response_model=list[TrialOut], summary="Recordings of a session")
def list_trials(
    session_id: int,
    principal: Principal = Depends(current_principal),
    db: Session = Depends(get_db, scope="function"),
) -> list[Trial]:
    session = session_of(db, principal, session_id)
    return list(db.scalars(select(Trial).where(Trial.session_id == session.id).order_by(Trial.id)))


@router.get("/trials/{trial_id}", response_model=TrialOut, summary="One recording and its parsed metadata")
def get_trial(
    trial_id: int,
    principal: Principal = Depends(current_principal),
    db: Session = Depends(get_db, scope="function"),
) -> Trial:
    return trial_of(db, principal, trial_id)


@router.patch("/trials/{trial_id}", response_model=TrialOut, summary="Label a recording")
def update_trial(
    trial_id: int,
    body: TrialPatch,
    principal: Principal = Depends(writer),
    db: Session = Depends(get_db, scope="function"),
) -> Trial:
    trial = trial_of(db, principal, trial_id)
    trial.label = body.label
    return trial


@router.get("/trials/{trial_id}/download", summary="The original file, byte for byte")
def download_trial(
    trial_id: int,
    request: Request,
    principal: Principal = Depends(current_principal),
    db: Session = Depends(get_db, scope="function"),
) -> FileResponse:
    trial = trial_of(db, principal, trial_id)
    path = request.app.state.settings.uploads_dir / trial.storage_key
    if not path.is_file():
        raise ApiError(410, "the stored file is missing; upload it again", code="file_missing")
    return FileResponse(path, filename=trial.original_name, media_type="application/octet-stream")


@router.delete(
    "/trials/{trial_id}",
    status_code=204,
    summary="Delete a recording and the jobs that only read it (with their results)",
)
def delete_trial(
    trial_id: int,
    request: Request,
    principal: Principal = Depends(writer),
    db: Session = Depends(get_db, scope="function"),
) -> Response:
    trial = trial_of(db, principal, trial_id)
    key = trial.storage_key
    settings = request.app.state.settings
    # Jobs that read only this recording go with it, with their result files.
    jobs = jobs_only_about(db, principal.team_id, {trial.id})
    files = result_files(settings, jobs)
    for job in jobs:
        db.delete(job)
    db.delete(trial)
    db.commit()
    for path in files:  # after the commit: a failed delete leaves every result in place
        path.unlink(missing_ok=True)
    remove_unreferenced(db, settings, [key])
    return Response(status_code=204)

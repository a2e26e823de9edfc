"""Recordings: streamed upload (parsed by the importers at once), listing, download, delete."""

from __future__ import annotations

import json
from typing import Any

from fastapi import APIRouter, Request, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse, JSONResponse
from python_multipart.exceptions import MultipartParseError
from sqlalchemy import select
from sqlalchemy.orm import Session
from starlette.requests import ClientDisconnect

from xcski import io as readers
from xcski.api.deps import (
    DbSession,
    Principal,
    RecordingDep,
    SessionDep,
    SettingsDep,
    UnitOfWorkRoute,
    Writer,
)
from xcski.api.errors import ApiError
from xcski.api.importing import load_for_api, stored_meta
from xcski.api.multipart import ParsedForm, read_upload
from xcski.api.schemas import TrialOut, TrialPatch
from xcski.api.scoping import session_of
from xcski.settings import Settings
from xcski.store import removal
from xcski.store.files import IncomingFile, UploadTooLarge
from xcski.store.models import Trial
from xcski.store.recordings import add_recording

router = APIRouter(prefix="/api/v1", tags=["recordings"], route_class=UnitOfWorkRoute)


def _parse(path: str, kind: str | None, options: dict[str, Any], filename: str) -> tuple[str, dict[str, Any]]:
    """Run the importer on the received file; a rejected file raises ApiError 422 with its message."""
    recording = load_for_api(path, kind, options, filename)
    return recording.kind, stored_meta(recording, options)


def _options(form: ParsedForm, filename: str) -> dict[str, Any]:
    """The importer options of an upload: the ``options`` JSON object, and a calibration document sent
    as its own part (``calibration``, a JSON/YAML file of at most 64 KB) rather than named by path.

    No option can name a file on the server: readers never open a path they are given as an option
    (issue #16), and a calibration must be an object, inline or uploaded.
    """
    try:
        options = json.loads(form.fields.get("options") or "{}")
    except json.JSONDecodeError as exc:
        raise ApiError(422, f"'options' must be a JSON object: {exc}", code="invalid_option") from exc
    if not isinstance(options, dict):
        raise ApiError(422, "'options' must be a JSON object", code="invalid_option")
    document = form.fields.get("calibration")
    if document is not None:
        if "calibration" in options:
            raise ApiError(
                422,
                "send the calibration once: as the 'calibration' part or in options",
                code="invalid_option",
            )
        source = form.part_filenames.get("calibration", "calibration")
        suffix = "." + source.rsplit(".", 1)[-1] if "." in source else ""
        try:
            options["calibration"] = readers.parse_calibration_text(document, source, suffix)
        except readers.ReadError as exc:
            raise ApiError(422, f"{filename}: {exc}", code="invalid_option") from exc
    return options


def _session_id(db: Session, principal: Principal, session_id: int) -> int:
    """The session's id if the principal's team owns it (404 otherwise); ends the read at once."""
    found = session_of(db, principal, session_id).id
    db.commit()  # no read transaction stays open while bytes stream in
    return found


def _store(
    db: Session, settings: Settings, session_id: int, incoming: IncomingFile, **row: Any
) -> tuple[dict[str, Any], int]:
    added = add_recording(db, settings, session_id, incoming, **row)
    db.commit()
    return TrialOut.model_validate(added.trial).model_dump(mode="json"), 201 if added.created else 200


def _existing_trial(db: Session, session_id: int, sha256: str) -> dict[str, Any] | None:
    trial = db.scalar(select(Trial).where(Trial.session_id == session_id, Trial.sha256 == sha256))
    db.commit()  # nothing stays open while the importer reads the file
    return None if trial is None else TrialOut.model_validate(trial).model_dump(mode="json")


@router.post(
    "/sessions/{session_id}/trials",
    response_model=TrialOut,
    status_code=201,
    summary="Upload one recording (multipart 'file'; optional 'kind', 'label', 'options', 'calibration')",
    responses={
        200: {"description": "the same file was already in this session"},
        413: {"description": "over XCSKI_MAX_UPLOAD_MB, or more than 16 form parts"},
        422: {"description": "the importer rejected the file, or an option is invalid"},
        431: {"description": "a form part's headers are longer than 16 KB"},
    },
)
async def upload_trial(
    session_id: int,
    request: Request,
    principal: Writer,
    db: DbSession,
    settings: SettingsDep,
) -> Response:
    # Every database call runs in the threadpool: a commit on the event loop that waits for the
    # write lock freezes every request of the process (issue #16).
    session_id = await run_in_threadpool(_session_id, db, principal, session_id)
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
        existing = await run_in_threadpool(_existing_trial, db, session_id, incoming.sha256)
        if existing is not None:
            return JSONResponse(existing, status_code=200)
        options = _options(form, filename)
        kind_hint = form.fields.get("kind") or None
        kind, meta = await run_in_threadpool(_parse, str(incoming.path), kind_hint, options, filename)
        body, status = await run_in_threadpool(
            _store,
            db,
            settings,
            session_id,
            incoming,
            kind=kind,
            meta=meta,
            original_name=filename,
            label=form.fields.get("label") or "",
        )
        return JSONResponse(body, status_code=status)
    finally:
        incoming.discard()  # no-op once committed (the temp file was renamed away)


@router.get("/sessions/{session_id}/trials", response_model=list[TrialOut], summary="Recordings of a session")
def list_trials(
    session: SessionDep,
    db: DbSession,
) -> list[Trial]:
    return list(db.scalars(select(Trial).where(Trial.session_id == session.id).order_by(Trial.id)))


@router.get("/trials/{trial_id}", response_model=TrialOut, summary="One recording and its parsed metadata")
def get_trial(
    trial: RecordingDep,
    db: DbSession,
) -> Trial:
    return trial


@router.patch("/trials/{trial_id}", response_model=TrialOut, summary="Label a recording")
def update_trial(
    body: TrialPatch,
    principal: Writer,
    trial: RecordingDep,
    db: DbSession,
) -> Trial:
    trial.label = body.label
    return trial


@router.get("/trials/{trial_id}/download", summary="The original file, byte for byte")
def download_trial(
    settings: SettingsDep,
    trial: RecordingDep,
    db: DbSession,
) -> FileResponse:
    path = settings.uploads_dir / trial.storage_key
    if not path.is_file():
        raise ApiError(410, "the stored file is missing; upload it again", code="file_missing")
    return FileResponse(path, filename=trial.original_name, media_type="application/octet-stream")


@router.delete(
    "/trials/{trial_id}",
    status_code=204,
    summary="Delete a recording and the jobs that only read it (with their results)",
)
def delete_trial(settings: SettingsDep, principal: Writer, trial: RecordingDep, db: DbSession) -> Response:
    removal.delete_recording(db, settings, trial, principal.team_id)
    return Response(status_code=204)

"""A recording after import: its preview (channels over time, markers or segments in 3-D) and a
re-import with changed options (units, rate), which marks the analyses made from the old import."""

from __future__ import annotations

import datetime as dt
from typing import Any, cast

from fastapi import APIRouter, Depends, Query, Request
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from sqlalchemy.orm import Session

from xcski.api.deps import Principal, UnitOfWorkRoute, current_principal, get_db, writer
from xcski.api.errors import ApiError
from xcski.api.importing import load_for_api, stored_meta
from xcski.api.schemas import TrialOut
from xcski.api.scoping import trial_of
from xcski.figures.recording_preview import preview
from xcski.store.models import Trial
from xcski.store.recordings import IMPORT_OPTIONS_KEY

router = APIRouter(prefix="/api/v1", tags=["recordings"], route_class=UnitOfWorkRoute)

# Trial.meta key: when the recording was last imported again with other options (UTC ISO). Analyses
# submitted before it used the old import and are shown as outdated.
REIMPORTED_AT_KEY = "reimported_at"


def _read(request: Request, trial: Trial, options: dict[str, Any]) -> Any:
    path = request.app.state.settings.uploads_dir / trial.storage_key
    if not path.is_file():
        raise ApiError(410, "the stored file is missing; upload it again", code="file_missing")
    return load_for_api(path, trial.kind, options, trial.original_name)


@router.get(
    "/trials/{trial_id}/preview",
    summary="Preview of a recording: channels over time (min/max-reduced) and, for c3d/MVNX, a 3-D view",
    description=(
        "Angles are shown in degrees: a channel stored in rad (rad/s) is drawn in deg (deg/s), and its "
        "entry in `channels` gives the shown `unit` beside the SI `stored_unit` of the stored arrays."
    ),
)
def preview_trial(
    trial_id: int,
    request: Request,
    channels: str | None = Query(None, max_length=4000, description="comma-separated channel names"),
    buckets: int = Query(600, ge=50, le=5000, description="time buckets of the reduced lines"),
    principal: Principal = Depends(current_principal),
    db: Session = Depends(get_db, scope="function"),
) -> JSONResponse:
    trial = trial_of(db, principal, trial_id)
    db.commit()  # nothing stays open while the file is read
    recording = _read(request, trial, dict(trial.meta.get(IMPORT_OPTIONS_KEY) or {}))
    wanted = [c for c in (channels or "").split(",") if c] or None
    try:
        body = preview(recording, wanted, buckets)
    except KeyError as exc:
        raise ApiError(422, f"{trial.original_name}: {exc.args[0]}", code="invalid_option") from exc
    body.update(
        trial_id=trial.id,
        kind=recording.kind,
        rate_hz=float(recording.rate),
        n_frames=recording.n_frames,
        duration_s=float(recording.duration),
    )
    return JSONResponse(body)


class ReimportIn(BaseModel):
    options: dict[str, Any] = Field(
        default_factory=dict, description="importer options (units, rate, …); replace the old ones"
    )


@router.post(
    "/trials/{trial_id}/reimport",
    response_model=TrialOut,
    summary="Import a stored recording again with other options; analyses of the old import become outdated",
    responses={422: {"description": "the importer rejected the file with these options"}},
)
def reimport_trial(
    trial_id: int,
    body: ReimportIn,
    request: Request,
    principal: Principal = Depends(writer),
    db: Session = Depends(get_db, scope="function"),
) -> Trial:
    trial = trial_of(db, principal, trial_id)
    options = dict(body.options)
    if "calibration" in options and not isinstance(options["calibration"], dict):
        raise ApiError(
            422, "'calibration' must be an object (channel → {gain, offset})", code="invalid_option"
        )
    old = trial.meta.get(IMPORT_OPTIONS_KEY) or {}
    if "calibration" in old and "calibration" not in options:
        options["calibration"] = old["calibration"]  # kept unless replaced
    recording = _read(request, trial, options)
    meta = stored_meta(recording, options)
    meta[REIMPORTED_AT_KEY] = dt.datetime.now(dt.UTC).isoformat()
    trial.meta = meta
    return trial


@router.get(
    "/trials/{trial_id}/import-options",
    summary="The options the importer asks for this recording (choices, guesses) and those it was read with",
)
def trial_import_options(
    trial_id: int,
    request: Request,
    principal: Principal = Depends(current_principal),
    db: Session = Depends(get_db, scope="function"),
) -> JSONResponse:
    trial = trial_of(db, principal, trial_id)
    db.commit()
    current = dict(trial.meta.get(IMPORT_OPTIONS_KEY) or {})
    current.pop("calibration", None)  # a calibration is changed by uploading it, not in this form
    try:
        _read(request, trial, {})
        asked: list[dict[str, Any]] = []
    except ApiError as exc:
        if exc.code != "import_options_needed":
            raise
        asked = list(cast(list[dict[str, Any]], exc.extra["options"]))  # set by read_error_answer
    names = {o["option"] for o in asked}
    # Options given at upload that the importer does not ask for (e.g. a column map) stay editable.
    asked += [
        {"option": k, "why": "given at import", "choices": [], "guess": None, "guess_basis": ""}
        for k in current
        if k not in names
    ]
    return JSONResponse({"trial_id": trial.id, "options": asked, "current": current})

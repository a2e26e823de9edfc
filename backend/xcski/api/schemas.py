"""Request and response models of the REST API (stable JSON for team tools)."""

from __future__ import annotations

import datetime as dt
from typing import Annotated, Any, Generic, Literal, TypeVar

from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from xcski.store.passwords import MAX_LENGTH, MIN_LENGTH, check_password

T = TypeVar("T")


def _as_utc(value: dt.datetime) -> dt.datetime:
    return value.replace(tzinfo=dt.UTC) if value.tzinfo is None else value.astimezone(dt.UTC)


# The database keeps UTC without an offset (models.utcnow); sent as RFC 3339 with its "Z", which the
# documented format date-time requires and which lets a browser show the coach's local time.
UtcDateTime = Annotated[dt.datetime, AfterValidator(_as_utc)]


# For routes that answer JSON or, with ?format=csv, a CSV file: both are documented.
JSON_OR_CSV: dict[int | str, dict[str, Any]] = {
    200: {
        "description": "JSON, or with ?format=csv a CSV file (units in the headers)",
        "content": {"text/csv": {"schema": {"type": "string"}}},
    }
}


class FieldError(BaseModel):
    loc: list[str] = Field(..., description="where: body, query or path, then the field names")
    msg: str
    type: str | None = None


class ErrorOut(BaseModel):
    """The body of every 4xx answer (api.errors)."""

    detail: str = Field(..., description="one sentence for a person")
    code: str = Field(..., description="a stable word for programs, e.g. not_found, invalid, file_missing")
    errors: list[FieldError] | None = Field(None, description="422 only: every field that was refused")


class Page(BaseModel, Generic[T]):
    items: list[T]
    total: int
    limit: int
    offset: int


class Health(BaseModel):
    status: Literal["ok"]
    version: str
    database: str
    executor: str


class LoginIn(BaseModel):
    email: str = Field(..., max_length=320)
    password: str = Field(..., max_length=1000)


class CoachOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    email: str
    name: str
    role: str
    active: bool


class TeamOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    name: str


class LoginOut(BaseModel):
    token: str
    token_type: Literal["bearer"] = "bearer"
    expires_at: UtcDateTime | None
    coach: CoachOut
    team: TeamOut


class MeOut(BaseModel):
    coach: CoachOut
    team: TeamOut


NewPassword = Annotated[
    str,
    Field(min_length=MIN_LENGTH, max_length=MAX_LENGTH, description="not one of the most common passwords"),
    AfterValidator(check_password),
]


class CoachIn(BaseModel):
    email: str = Field(..., pattern=r"^[^@\s]+@[^@\s]+\.[^@\s]+$", max_length=320)
    name: str = Field(..., min_length=1, max_length=200)
    password: NewPassword
    role: Literal["admin", "coach", "viewer"] = "coach"


class CoachPatch(BaseModel):
    name: str | None = Field(None, min_length=1, max_length=200)
    role: Literal["admin", "coach", "viewer"] | None = None
    active: bool | None = None
    password: NewPassword | None = None


class PasswordChange(BaseModel):
    current_password: str = Field(..., max_length=1000)
    new_password: NewPassword


class TokenIn(BaseModel):
    name: str = Field(..., min_length=1, max_length=200)
    expires_days: int | None = Field(None, ge=1, le=3650)


class TokenOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    name: str
    kind: str
    prefix: str
    created_at: UtcDateTime
    expires_at: UtcDateTime | None
    last_used_at: UtcDateTime | None


class TokenCreated(TokenOut):
    token: str = Field(..., description="the secret; shown only once")


class AthleteIn(BaseModel):
    name: str = Field(..., min_length=1, max_length=200)
    sex: Literal["female", "male", "other"] | None = None
    birth_year: int | None = Field(None, ge=1900, le=2100)
    height_m: float | None = Field(None, gt=0.5, lt=2.6, description="height in metres")
    mass_kg: float | None = Field(None, gt=15, lt=250, description="body mass in kg")
    notes: str = Field("", max_length=10_000)


# In a patch, a field left out stays as it is and null clears it, so only fields the database may
# hold empty accept null; the others are typed without None (their default is never validated, and
# an explicit null is a 422 that names the field, not a NOT NULL failure at commit).


def _drop_default(schema: dict[str, Any]) -> None:
    schema.pop("default", None)  # "left out" is the default, not null, which the type refuses


def _optional(**constraints: Any) -> Any:
    """A patch field that may be left out but, when sent, must not be null."""
    return Field(None, json_schema_extra=_drop_default, **constraints)


class AthletePatch(BaseModel):
    name: str = _optional(min_length=1, max_length=200)
    sex: Literal["female", "male", "other"] | None = None
    birth_year: int | None = Field(None, ge=1900, le=2100)
    height_m: float | None = Field(None, gt=0.5, lt=2.6)
    mass_kg: float | None = Field(None, gt=15, lt=250)
    notes: str = _optional(max_length=10_000)
    archived: bool = _optional(description="hidden from the roster, everything kept; false brings it back")


class AthleteOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    name: str
    sex: str | None
    birth_year: int | None
    height_m: float | None
    mass_kg: float | None
    notes: str
    archived: bool = False
    created_at: UtcDateTime
    last_session_date: dt.date | None = None
    session_count: int = 0


class SessionIn(BaseModel):
    athlete_id: int
    date: dt.date
    place: str = Field("", max_length=200)
    technique: str = Field("skating", max_length=50)
    snow_temperature_c: float | None = Field(None, ge=-60, le=20)
    air_temperature_c: float | None = Field(None, ge=-60, le=50)
    notes: str = Field("", max_length=10_000)


class SessionPatch(BaseModel):
    date: dt.date = _optional()
    place: str = _optional(max_length=200)
    technique: str = _optional(max_length=50)
    snow_temperature_c: float | None = Field(None, ge=-60, le=20)
    air_temperature_c: float | None = Field(None, ge=-60, le=50)
    notes: str = _optional(max_length=10_000)


class SessionOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    athlete_id: int
    date: dt.date
    place: str
    technique: str
    snow_temperature_c: float | None
    air_temperature_c: float | None
    notes: str
    created_at: UtcDateTime
    trial_count: int = 0


class TrialOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    session_id: int
    kind: str
    original_name: str
    sha256: str
    size_bytes: int
    meta: dict[str, Any]
    label: str
    created_at: UtcDateTime


class TrialPatch(BaseModel):
    label: str = Field(..., max_length=200)


class JobIn(BaseModel):
    kind: str = Field(..., max_length=30)
    params: dict[str, Any] = Field(default_factory=dict)
    trial_ids: list[int] = Field(default_factory=list, max_length=500)
    session_id: int | None = Field(
        None,
        ge=1,
        le=2**31 - 1,  # the id columns' range (api.scoping.MAX_ID)
        description="the session the job is started for (default: the one session of its recordings)",
    )


class RetryIn(BaseModel):
    params: dict[str, Any] | None = None


class JobOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    kind: str
    params: dict[str, Any]
    trial_ids: list[int]
    session_id: int | None = None
    athlete_id: int | None = None
    status: str
    progress: float
    stage: str
    error: str | None
    attempts: int
    retry_of: int | None
    created_at: UtcDateTime
    started_at: UtcDateTime | None
    finished_at: UtcDateTime | None
    result_summary: dict[str, Any] | None
    has_artifact: bool = False

"""Store a recording that is already on this machine (demo, bulk import) exactly as an upload would:
parsed by the importers first, then content-addressed, then one Trial row."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from xcski import io as readers
from xcski.settings import Settings
from xcski.store.files import IncomingFile, commit_upload, remove_upload
from xcski.store.models import TrainingSession, Trial


def ingest_file(
    db: Session,
    settings: Settings,
    session: TrainingSession,
    path: Path,
    *,
    original_name: str | None = None,
    kind: str | None = None,
    label: str = "",
    options: dict[str, Any] | None = None,
) -> Trial:
    """Raises ``xcski.io.ReadError`` (nothing stored) when the importer rejects the file."""
    recording = readers.load(path, kind=kind, **(options or {}))
    incoming = IncomingFile(settings.tmp_dir, limit_bytes=1 << 62)
    try:
        with open(path, "rb") as src:
            for chunk in iter(lambda: src.read(1 << 20), b""):
                incoming.write(chunk)
        existing = db.scalar(
            select(Trial).where(Trial.session_id == session.id, Trial.sha256 == incoming.sha256)
        )
        if existing is not None:
            return existing
        key = commit_upload(incoming, settings.uploads_dir)
    finally:
        incoming.discard()
    meta = recording.summary()
    if options:
        meta["import_options"] = options  # xcski.jobs.inputs.IMPORT_OPTIONS_KEY: jobs re-read with them
    trial = Trial(
        session_id=session.id,
        kind=recording.kind,
        original_name=original_name or path.name,
        sha256=incoming.sha256,
        size_bytes=incoming.size,
        meta=meta,
        storage_key=key,
        label=label,
    )
    db.add(trial)
    db.flush()
    return trial


def copy_tree(src: Path, dst: Path) -> None:
    dst.mkdir(parents=True, exist_ok=True)
    for item in src.iterdir():
        if item.is_file():
            shutil.copy2(item, dst / item.name)


def remove_unreferenced(db: Session, settings: Settings, keys: set[str] | list[str]) -> None:
    """Delete stored files no trial references any more (after the rows went; files are shared by hash)."""
    for key in set(keys):
        if db.scalar(select(func.count()).select_from(Trial).where(Trial.storage_key == key)) == 0:
            remove_upload(settings.uploads_dir, key)

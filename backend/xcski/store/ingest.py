"""Store a recording that is already on this machine (demo, bulk import) exactly as an upload would:
parsed by the importers first, then content-addressed, then one Trial row."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from sqlalchemy.orm import Session

from xcski import io as readers
from xcski.settings import Settings
from xcski.store.files import IncomingFile
from xcski.store.models import TrainingSession, Trial
from xcski.store.recordings import IMPORT_OPTIONS_KEY, add_recording

__all__ = ["copy_tree", "ingest_file"]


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
    meta = recording.summary()
    if options:
        meta[IMPORT_OPTIONS_KEY] = options  # jobs re-read the file with them
    incoming = IncomingFile(settings.tmp_dir, limit_bytes=1 << 62)
    try:
        with open(path, "rb") as src:
            for chunk in iter(lambda: src.read(1 << 20), b""):
                incoming.write(chunk)
        added = add_recording(
            db,
            settings,
            session.id,
            incoming,
            kind=recording.kind,
            meta=meta,
            original_name=original_name or path.name,
            label=label,
        )
    finally:
        incoming.discard()
    return added.trial


def copy_tree(src: Path, dst: Path) -> None:
    dst.mkdir(parents=True, exist_ok=True)
    for item in src.iterdir():
        if item.is_file():
            shutil.copy2(item, dst / item.name)

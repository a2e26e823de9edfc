"""Store a recording that is already on this machine (demo, bulk import) exactly as an upload would:
parsed by the importers first, then content-addressed, then one Trial row."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session, defer

from xcski import io as readers
from xcski.settings import Settings
from xcski.store.files import IncomingFile
from xcski.store.models import Job, TrainingSession, Trial
from xcski.store.recordings import IMPORT_OPTIONS_KEY, add_recording, remove_unreferenced

__all__ = ["copy_tree", "ingest_file", "jobs_only_about", "remove_unreferenced", "result_files"]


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


def jobs_only_about(db: Session, team_id: int, trial_ids: set[int]) -> list[Job]:
    """The team's jobs that read some of `trial_ids` and no recording that will still exist.

    Deleting a session or a recording deletes these jobs with their result files: their results
    describe nothing that is left. A job that also read a recording that stays (a comparison
    across sessions, say) keeps its row and results.
    """
    if not trial_ids:
        return []
    jobs = db.scalars(select(Job).options(defer(Job.log)).where(Job.team_id == team_id))
    touched = [j for j in jobs if j.trial_ids and {int(t) for t in j.trial_ids} & trial_ids]
    others = {int(t) for j in touched for t in j.trial_ids} - trial_ids
    alive = set(db.scalars(select(Trial.id).where(Trial.id.in_(others)))) if others else set()
    return [j for j in touched if not ({int(t) for t in j.trial_ids} & alive)]


def result_files(settings: Settings, jobs: list[Job]) -> list[Path]:
    """Every stored result file of these jobs (one per attempt that wrote one)."""
    paths: set[Path] = set()
    for job in jobs:
        if job.result_artifact:
            paths.add(settings.results_dir / job.result_artifact)
        paths.update(settings.results_dir.glob(f"{job.id}-*.npz"))
    return sorted(paths)

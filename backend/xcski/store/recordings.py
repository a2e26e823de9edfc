"""Adding a recording and removing stored files, atomically with the rows that reference them.

Stored files are content-addressed and shared (the same bytes uploaded by two teams are one file), so
whether a file may go depends on every team's rows. Two writers used to race here: a delete counted
0 references and unlinked the file while an upload of the same bytes had already found it in place
and was about to commit its row, which then pointed at nothing (issue #16: 21 of 150 tries). Both
sides now hold the storage lock from their decision until their transaction ends:

- adding: lock → is the file already in this session → move it into place → insert the row → commit;
- removing: (rows already deleted and committed) → lock → count references → unlink the unreferenced
  → commit.

The lock is the database's own write lock on SQLite (``BEGIN IMMEDIATE``) and a transaction-scoped
advisory lock on PostgreSQL, so it holds across web processes, job workers and the CLI alike.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from xcski.settings import Settings
from xcski.store.db import write_lock
from xcski.store.files import IncomingFile, commit_upload, remove_upload, storage_key_for
from xcski.store.models import Trial

# Trial.meta key of the options a recording was imported with: jobs re-read the file with them.
IMPORT_OPTIONS_KEY = "import_options"
# pg_advisory_xact_lock key of the upload store ("xcski up" in ASCII)
STORAGE_LOCK_KEY = 0x7863_736B_6920_7570 & 0x7FFF_FFFF_FFFF_FFFF


def storage_lock(db: Session) -> None:
    """Take the storage lock for the rest of this transaction (released by its commit or rollback);
    on SQLite it must be the transaction's first step or follow a write (store.db.write_lock)."""
    write_lock(db, STORAGE_LOCK_KEY)


@dataclass(frozen=True)
class Added:
    trial: Trial
    created: bool  # False: the same bytes were already a recording of this session


def add_recording(
    db: Session,
    settings: Settings,
    session_id: int,
    incoming: IncomingFile,
    *,
    kind: str,
    meta: dict[str, Any],
    original_name: str,
    label: str = "",
) -> Added:
    """Store a received (already parsed) file and its Trial row under the storage lock (flushed; the
    caller commits, which ends the lock).

    The same bytes uploaded twice into one session give the existing recording, also when the two
    uploads race: on SQLite the lock orders them; on PostgreSQL the unique (session, sha256)
    constraint decides, and the loser (whose transaction is rolled back) reads the winner's row.
    """
    try:
        storage_lock(db)
        existing = _existing(db, session_id, incoming.sha256)
        if existing is not None:
            incoming.discard()
            return Added(existing, created=False)
        key = commit_upload(incoming, settings.uploads_dir)
        trial = Trial(
            session_id=session_id,
            kind=kind,
            original_name=original_name,
            sha256=incoming.sha256,
            size_bytes=incoming.size,
            meta=meta,
            storage_key=key,
            label=label[:200],
        )
        db.add(trial)
        db.flush()
        return Added(trial, created=True)
    except IntegrityError:
        db.rollback()
        existing = _existing(db, session_id, incoming.sha256)
        if existing is None:
            raise
        return Added(existing, created=False)
    except BaseException:
        db.rollback()  # the row is gone; the file goes too unless another recording has it
        remove_unreferenced(db, settings, [storage_key_for(incoming.sha256)])
        db.commit()
        raise


def _existing(db: Session, session_id: int, sha256: str) -> Trial | None:
    return db.scalar(select(Trial).where(Trial.session_id == session_id, Trial.sha256 == sha256))


def remove_unreferenced(db: Session, settings: Settings, keys: set[str] | list[str]) -> None:
    """Unlink the stored files of ``keys`` that no recording references any more.

    Call it after the rows that referenced them are deleted. It takes the storage lock, so the count
    and the unlink are one step for every other writer; the caller's commit (or rollback) ends it.
    """
    keys = sorted(set(keys))
    if not keys:
        return
    storage_lock(db)
    referenced = set(
        db.scalars(select(Trial.storage_key).where(Trial.storage_key.in_(keys)).group_by(Trial.storage_key))
    )
    for key in keys:
        if key not in referenced:
            remove_upload(settings.uploads_dir, key)

"""Content-addressed upload storage and atomic result artifacts.

Uploads are stored as ``uploads/<sha[:2]>/<sha>``: the same bytes uploaded twice take one file, and a
file is removed only when no trial references it any more.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np


class UploadTooLarge(Exception):
    def __init__(self, limit_bytes: int) -> None:
        super().__init__(f"upload exceeds the limit of {limit_bytes // (1024 * 1024)} MB")
        self.limit_bytes = limit_bytes


class IncomingFile:
    """A file being received in chunks: written to a temp file while its sha256 is computed."""

    def __init__(self, tmp_dir: Path, limit_bytes: int) -> None:
        tmp_dir.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix="upload-", dir=tmp_dir)
        self.path = Path(name)
        self._fh = os.fdopen(fd, "wb")
        self._sha = hashlib.sha256()
        self.size = 0
        self.limit_bytes = limit_bytes

    def write(self, chunk: bytes) -> None:
        self.size += len(chunk)
        if self.size > self.limit_bytes:
            raise UploadTooLarge(self.limit_bytes)
        self._sha.update(chunk)
        self._fh.write(chunk)

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()

    @property
    def sha256(self) -> str:
        return self._sha.hexdigest()

    def discard(self) -> None:
        if not self._fh.closed:
            self._fh.close()
        self.path.unlink(missing_ok=True)


def storage_key_for(sha256: str) -> str:
    return f"{sha256[:2]}/{sha256}"


def commit_upload(incoming: IncomingFile, uploads_dir: Path) -> str:
    """Move a received file to its content address (atomic rename); returns the storage key."""
    incoming.close()
    key = storage_key_for(incoming.sha256)
    final = uploads_dir / key
    final.parent.mkdir(parents=True, exist_ok=True)
    if final.exists():
        incoming.path.unlink(missing_ok=True)
    else:
        os.replace(incoming.path, final)
    return key


def remove_upload(uploads_dir: Path, key: str) -> None:
    (uploads_dir / key).unlink(missing_ok=True)


def write_atomic(path: Path, data: bytes) -> None:
    """Write to a temporary file in the same folder, then rename: readers never see half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".part", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_npz_atomic(path: Path, arrays: dict[str, np.ndarray]) -> None:
    # Stored uncompressed: deflating a 30-stroke simulation's 3 MB of float arrays took 0.15 s of the
    # coach's wait for 30 % less disk, and every result page that opens the file would inflate it again.
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)  # type: ignore[arg-type]  # numpy's stub types **kwds as its allow_pickle flag
    write_atomic(path, buffer.getvalue())


def write_json_atomic(path: Path, payload: Any) -> None:
    write_atomic(path, json.dumps(payload).encode())

"""Streaming multipart/form-data reader: file parts go straight to disk, never whole into memory.

Starlette's own form parser reads the entire body before the endpoint runs, so a size limit could only
be enforced after the fact; here the limit is checked chunk by chunk and the connection's bytes are
hashed as they arrive.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from python_multipart.multipart import MultipartParser, parse_options_header
from starlette.requests import Request

from xcski.api.errors import ApiError
from xcski.store.files import IncomingFile

MAX_FIELD_BYTES = 64 * 1024
# python-multipart buffers part headers without a limit: one chunked request with a 300 MB header
# grew a web process by 320 MB (issue #16). A browser's part headers are a few hundred bytes.
MAX_PART_HEADER_BYTES = 16 * 1024
MAX_PARTS = 16  # file, kind, label, options, calibration … with room to spare


@dataclass
class ParsedForm:
    fields: dict[str, str] = field(default_factory=dict)
    file: IncomingFile | None = None
    filename: str | None = None
    # filenames of the small parts sent as files (a calibration document, say), by field name
    part_filenames: dict[str, str] = field(default_factory=dict)

    def discard(self) -> None:
        if self.file is not None:
            self.file.discard()


async def read_upload(
    request: Request, tmp_dir: Path, limit_bytes: int, file_field: str = "file"
) -> ParsedForm:
    content_type, params = parse_options_header(request.headers.get("content-type", ""))
    if content_type != b"multipart/form-data" or b"boundary" not in params:
        raise ApiError(415, "send the file as multipart/form-data with a 'file' field")
    declared = request.headers.get("content-length")
    if declared and declared.isdigit() and int(declared) > limit_bytes + MAX_FIELD_BYTES:
        raise ApiError(413, f"the file is larger than the limit of {limit_bytes // (1024 * 1024)} MB")

    form = ParsedForm()
    state: dict[str, object] = {
        "headers": {},
        "field": b"",
        "name": None,
        "filename": None,
        "buf": bytearray(),
    }
    header_field, header_value = bytearray(), bytearray()
    counts = {"parts": 0, "header_bytes": 0}

    def on_part_begin() -> None:
        state["headers"] = {}
        state["name"] = state["filename"] = None
        state["buf"] = bytearray()
        counts["parts"] += 1
        counts["header_bytes"] = 0
        if counts["parts"] > MAX_PARTS:
            raise ApiError(413, f"the upload has more than {MAX_PARTS} form parts")

    def _count_header(n: int) -> None:
        counts["header_bytes"] += n
        if counts["header_bytes"] > MAX_PART_HEADER_BYTES:
            raise ApiError(431, f"a form part's headers are longer than {MAX_PART_HEADER_BYTES // 1024} KB")

    def on_header_field(data: bytes, start: int, end: int) -> None:
        _count_header(end - start)
        header_field.extend(data[start:end])

    def on_header_value(data: bytes, start: int, end: int) -> None:
        _count_header(end - start)
        header_value.extend(data[start:end])

    def on_header_end() -> None:
        state["headers"][bytes(header_field).lower()] = bytes(header_value)  # type: ignore[index]  # a dict, set above
        header_field.clear()
        header_value.clear()

    def on_headers_finished() -> None:
        disposition = state["headers"].get(b"content-disposition", b"")  # type: ignore[attr-defined]  # state holds mixed values; "headers" is the dict set above
        _, opts = parse_options_header(disposition)
        name = opts.get(b"name", b"").decode("utf-8", "replace")
        filename = opts.get(b"filename")
        state["name"] = name
        if filename is not None and name == file_field:
            if form.file is not None:
                raise ApiError(400, "send one file per request")
            form.file = IncomingFile(tmp_dir, limit_bytes)
            form.filename = (
                Path(filename.decode("utf-8", "replace").replace("\\", "/")).name[:500] or "upload"
            )
            state["filename"] = form.filename
        elif filename is not None and name:
            part_name = Path(filename.decode("utf-8", "replace").replace("\\", "/")).name
            form.part_filenames[name] = part_name[:200]

    def on_part_data(data: bytes, start: int, end: int) -> None:
        if state["filename"] is not None and form.file is not None:
            form.file.write(data[start:end])
        else:
            buf = state["buf"]
            assert isinstance(buf, bytearray)
            buf.extend(data[start:end])
            if len(buf) > MAX_FIELD_BYTES:
                raise ApiError(413, f"form field '{state['name']}' is too long")

    def on_part_end() -> None:
        if state["filename"] is None and state["name"]:
            buf = state["buf"]
            assert isinstance(buf, bytearray)
            form.fields[str(state["name"])] = buf.decode("utf-8", "replace")

    parser = MultipartParser(
        params[b"boundary"],
        {
            "on_part_begin": on_part_begin,
            "on_header_field": on_header_field,
            "on_header_value": on_header_value,
            "on_header_end": on_header_end,
            "on_headers_finished": on_headers_finished,
            "on_part_data": on_part_data,
            "on_part_end": on_part_end,
        },
    )
    try:
        async for chunk in request.stream():
            parser.write(chunk)
        parser.finalize()
    except BaseException:
        form.discard()
        raise
    if form.file is None:
        raise ApiError(422, "no file in the upload: the form needs a 'file' field")
    form.file.close()
    return form

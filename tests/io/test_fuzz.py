"""Fuzzing: every reader, fed random and mutated files, raises nothing but ReadError.

The budget is bounded so ``make test`` stays fast; ``make fuzz`` sets ``XCSKI_FUZZ_SECONDS`` (default
here 30) and the example counts scale with it. Mutations start from the real example files of each
format (docs/examples) so the fuzzer gets past the magic numbers into headers, parameters and rows.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from xcski.io import (
    ReadError,
    load,
    read_binding_force,
    read_button_log,
    read_c3d,
    read_calibration,
    read_imu_csv,
    read_mvnx,
)

from ..conftest import REPO

EXAMPLES = REPO / "docs" / "examples"
DEFAULT_SECONDS = 30.0
SCALE = max(1.0, float(os.environ.get("XCSKI_FUZZ_SECONDS", DEFAULT_SECONDS)) / DEFAULT_SECONDS)

pytestmark = pytest.mark.fuzz


def budget(n: int) -> Any:
    return settings(
        max_examples=int(n * SCALE),
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )


@st.composite
def mutated(draw: st.DrawFn, seed: bytes, focus: int | None = None) -> bytes:
    """Byte flips, inserted/deleted runs, duplicated slices and truncation of a valid file."""
    blob = bytearray(seed)
    limit = min(len(blob), focus) if focus else len(blob)
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["flip", "insert", "delete", "dup", "truncate", "digits"]))
        at = draw(st.integers(0, max(limit - 1, 0)))
        if op == "flip" and blob:
            blob[at % len(blob)] = draw(st.integers(0, 255))
        elif op == "insert":
            blob[at:at] = draw(st.binary(min_size=1, max_size=16))
        elif op == "delete":
            del blob[at : at + draw(st.integers(1, 64))]
        elif op == "dup":
            blob[at:at] = blob[at : at + draw(st.integers(1, 256))]
        elif op == "truncate":
            del blob[at:]
        elif op == "digits":
            blob[at:at] = draw(
                st.sampled_from([b"1e308", b"-0", b"nan", b"inf", b"9" * 40, b",", b";", b"\t", b"\n"])
            )
    return bytes(blob)


TEXTISH = st.text(alphabet="0123456789.,;\t\n -+eE[]()abgxyzstimeacc_gyrleftrightfz:#", max_size=600)


def _only_read_errors(reader: Callable[..., Any], blob: bytes, suffix: str, **options: Any) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"fuzz{suffix}"
        path.write_bytes(blob)
        try:
            reader(path, **options)
        except ReadError as exc:
            assert str(path) in str(exc)  # the message names the file


def _seed(name: str) -> bytes:
    return (EXAMPLES / name).read_bytes()


@budget(60)
@given(st.one_of(st.binary(max_size=4096), mutated(_seed("markers.c3d"), focus=1536)))
def test_fuzz_c3d(blob: bytes) -> None:
    _only_read_errors(read_c3d, blob, ".c3d")
    _only_read_errors(read_c3d, blob, ".c3d", engine="ezc3d")  # ezc3d in its forked child


@budget(150)
@given(st.one_of(st.binary(max_size=2048), TEXTISH.map(str.encode), mutated(_seed("walk.mvnx"))))
def test_fuzz_mvnx(blob: bytes) -> None:
    _only_read_errors(read_mvnx, blob, ".mvnx")


@budget(200)
@given(st.one_of(TEXTISH.map(str.encode), mutated(_seed("imu.csv")), mutated(_seed("imu_yei.csv"))))
def test_fuzz_imu_csv(blob: bytes) -> None:
    _only_read_errors(read_imu_csv, blob, ".csv")
    _only_read_errors(
        read_imu_csv, blob, ".csv", acc_unit="g", gyro_unit="deg/s", rate=100.0, repair_timestamps=True
    )


@budget(200)
@given(
    st.one_of(
        TEXTISH.map(str.encode),
        mutated(_seed("binding_force_excel.csv")),
        mutated(_seed("binding_force_raw_volts.txt")),
    )
)
def test_fuzz_binding_force(blob: bytes) -> None:
    _only_read_errors(read_binding_force, blob, ".txt")
    _only_read_errors(
        read_binding_force,
        blob,
        ".txt",
        unit="N",
        rate=1000.0,
        calibration=read_calibration(EXAMPLES / "binding_calibration.yaml"),
    )


@budget(200)
@given(st.one_of(TEXTISH.map(str.encode), mutated(_seed("button_log.csv"))))
def test_fuzz_button_log(blob: bytes) -> None:
    _only_read_errors(read_button_log, blob, ".csv")
    _only_read_errors(read_button_log, blob, ".csv", time_unit="ms", repair_timestamps=True)


@budget(150)
@given(
    st.one_of(
        st.binary(max_size=1024),
        TEXTISH.map(str.encode),
        st.sampled_from(sorted(p.name for p in EXAMPLES.iterdir())).flatmap(lambda n: mutated(_seed(n))),
    )
)
def test_fuzz_load_with_detection(blob: bytes) -> None:
    _only_read_errors(load, blob, ".dat")

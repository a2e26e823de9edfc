"""numba's kernel cache lives in a folder named by the engines' sources, so a change to any engine
file (not only the one defining a kernel) can never let a stale compiled kernel run."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from xcski import sources_digest

from .support import REPO


def test_the_digest_follows_every_source_file(tmp_path: Path) -> None:
    (tmp_path / "sim").mkdir()
    (tmp_path / "sim" / "integrator.py").write_text("def rhs(): pass\n")
    (tmp_path / "sim" / "dynamics.py").write_text("G = 9.81\n")
    (tmp_path / "notes.txt").write_text("not a source")
    first = sources_digest(tmp_path)
    assert len(first) == 16 and first == sources_digest(tmp_path)
    (tmp_path / "notes.txt").write_text("changed, but not a source")
    assert sources_digest(tmp_path) == first
    (tmp_path / "sim" / "dynamics.py").write_text("G = 9.80665\n")  # another file than the kernel's
    assert sources_digest(tmp_path) != first


def _cache_dir(env: dict[str, str]) -> str:
    code = "import xcski, numba.core.config as c; print(c.CACHE_DIR)"
    run = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True, cwd=REPO
    )
    return run.stdout.strip()


def test_numba_caches_in_a_folder_per_engine_version_unless_told(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(tmp_path)
    engines = REPO / "backend" / "xcski" / "engines"
    assert _cache_dir(env) == str(tmp_path / "xcski" / "numba" / sources_digest(engines))
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "mine")
    assert _cache_dir(env) == str(tmp_path / "mine")

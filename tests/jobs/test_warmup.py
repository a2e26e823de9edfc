"""A fresh pool worker loads the engines before its first job (jobs.warmup): in a clean interpreter,
warm_up imports every job kind's module and runs without logging a failure (it never raises, so a
silent failure is what this guards against)."""

from __future__ import annotations

import json
import subprocess
import sys

from xcski.jobs.registry import available_kinds

SCRIPT = """
import json, logging, sys
records = []
class Keep(logging.Handler):
    def emit(self, record):
        records.append(record.getMessage())
logging.getLogger().addHandler(Keep())
from xcski.jobs.warmup import warm_up
seconds = warm_up()
print(json.dumps({"seconds": seconds, "errors": records, "modules": sorted(sys.modules)}))
"""


def test_warm_up_loads_every_job_kind_without_error() -> None:
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=600, check=True
    )
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert report["errors"] == []
    modules = set(report["modules"])
    for kind in available_kinds().values():
        assert kind.module_name in modules, kind.module_name
    assert "xcski.engines.simulation.integrator" in modules

"""docker-compose.yml, Dockerfile and .env.example (issue 8).

There is no Docker engine on our machines, so: (1) the compose file is validated — by
`docker compose config` when the client has the compose plugin, otherwise by reading the YAML with
pyyaml and resolving ${...} from .env.example the way compose does — and the same structural rules are
checked on the result either way; (2) the exact commands the containers run are read from the compose
file and run as local processes (PostgreSQL, dask scheduler, dask worker, app), with only host names,
ports and the /data volume mapped to loopback and a temp dir, and a job is driven through them.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import psutil
import pytest
import yaml
from xcski import io as readers
from xcski.engines.poles import synthetic

from ..support import REPO, free_port, wait_job
from .cluster import BIN, DaskCluster, PostgresCluster, Proc, _wait_port, wait_health

COMPOSE = REPO / "docker-compose.yml"
ENV_EXAMPLE = REPO / ".env.example"
DOCKERFILE = REPO / "Dockerfile"
INTERPOLATION = re.compile(r"\$\{([A-Za-z_][A-Za-z0-9_]*)(?:(:?[-?])([^}]*))?\}")


def env_example() -> dict[str, str]:
    values = {}
    for line in ENV_EXAMPLE.read_text().splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            key, _, value = line.partition("=")
            values[key.strip()] = value.strip()
    return values


def interpolate(value: Any, env: dict[str, str]) -> Any:
    """Compose's ${VAR}, ${VAR:-default}, ${VAR-default}, ${VAR:?error} and $$ (a literal $)."""
    if isinstance(value, dict):
        return {k: interpolate(v, env) for k, v in value.items()}
    if isinstance(value, list):
        return [interpolate(v, env) for v in value]
    if not isinstance(value, str):
        return value

    def one(m: re.Match[str]) -> str:
        name, op, arg = m.group(1), m.group(2), m.group(3) or ""
        have = env.get(name)
        if op == ":-":
            return have if have else arg
        if op == "-":
            return have if have is not None else arg
        if op in (":?", "?"):
            if not have if op == ":?" else have is None:
                raise ValueError(f"{name}: {arg}")
            return have or ""
        return have or ""

    return INTERPOLATION.sub(one, value.replace("$$", "\0")).replace("\0", "$")


def _compose_plugin() -> bool:
    docker = shutil.which("docker")
    if docker is None:
        return False
    r = subprocess.run([docker, "compose", "version"], capture_output=True, text=True, timeout=30)
    return r.returncode == 0


def resolved_compose(profile: str | None = None) -> dict[str, Any]:
    """The compose model after interpolation with .env.example values (services of `profile` too)."""
    if _compose_plugin():
        argv = ["docker", "compose", "--env-file", str(ENV_EXAMPLE), "-f", str(COMPOSE)]
        argv += ["--profile", profile] if profile else []
        r = subprocess.run([*argv, "config", "--format", "json"], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        return json.loads(r.stdout)
    # This client has no compose plugin ("docker: unknown command: docker compose"): read the YAML.
    # yaml.safe_load resolves the anchors and `<<` merge keys as compose does.
    model = interpolate(yaml.safe_load(COMPOSE.read_text()), env_example())
    model["services"] = {
        name: svc
        for name, svc in model["services"].items()
        if not svc.get("profiles") or (profile is not None and profile in svc["profiles"])
    }
    return model


def _mounts(service: dict[str, Any]) -> dict[str, str]:
    """target -> source for named-volume mounts, from either the short or the long syntax."""
    out = {}
    for v in service.get("volumes", []):
        if isinstance(v, str):
            source, target = v.split(":")[:2]
        else:
            source, target = v["source"], v["target"]
        out[target] = source
    return out


def _environment(service: dict[str, Any]) -> dict[str, str]:
    env = service.get("environment") or {}
    if isinstance(env, list):
        env = dict(item.split("=", 1) for item in env)
    return {k: "" if v is None else str(v) for k, v in env.items()}


def test_compose_file_services_volumes_and_profiles() -> None:
    full = resolved_compose()
    lite = resolved_compose("lite")
    assert set(full["services"]) == {"postgres", "scheduler", "worker", "app"}
    assert set(lite["services"]) == {"postgres", "scheduler", "worker", "app", "app-lite"}
    s = lite["services"]
    # app, scheduler and worker run one image built from our Dockerfile (workers import the same xcski).
    ours = ("app", "app-lite", "scheduler", "worker")
    assert len({s[n]["image"] for n in ours}) == 1
    assert all(Path(s[n]["build"]["dockerfile"]).name == "Dockerfile" for n in ours)
    assert s["app"]["command"][:2] == ["xcski", "serve"] and s["app-lite"]["command"][:2] == [
        "xcski",
        "serve",
    ]
    assert s["scheduler"]["command"][:2] == ["dask", "scheduler"]
    assert s["worker"]["command"][:2] == ["dask", "worker"] and "--nthreads" in s["worker"]["command"]
    assert re.fullmatch(r"postgres:15\.\d+(-\w+)?", s["postgres"]["image"])
    for name in ("app", "app-lite"):
        assert "/api/v1/health" in " ".join(s[name]["healthcheck"]["test"])
    # Named volumes: the database, and one data volume that the app and every worker share.
    declared = set(full["volumes"])
    assert _mounts(s["postgres"])["/var/lib/postgresql/data"] in declared
    assert _mounts(s["app"])["/data"] == _mounts(s["worker"])["/data"] in declared
    assert (
        _mounts(s["app-lite"])["/data"] in declared
        and _mounts(s["app-lite"])["/data"] != _mounts(s["app"])["/data"]
    )
    # The full app talks to PostgreSQL and the scheduler; the lite one to neither (SQLite + local pool).
    app_env, lite_env = _environment(s["app"]), _environment(s["app-lite"])
    sched_port = s["scheduler"]["command"][s["scheduler"]["command"].index("--port") + 1]
    assert app_env["XCSKI_DASK_SCHEDULER"] == f"tcp://scheduler:{sched_port}"
    assert s["worker"]["command"][2] == app_env["XCSKI_DASK_SCHEDULER"]
    user, password, db = (env_example()[k] for k in ("POSTGRES_USER", "POSTGRES_PASSWORD", "POSTGRES_DB"))
    assert app_env["XCSKI_DATABASE_URL"] == f"postgresql+psycopg://{user}:{password}@postgres:5432/{db}"
    assert "XCSKI_DATABASE_URL" not in lite_env and "XCSKI_DASK_SCHEDULER" not in lite_env
    assert "depends_on" not in s["app-lite"]
    assert {"postgres", "scheduler"} <= set(s["app"]["depends_on"])


def test_every_compose_variable_is_documented_in_env_example() -> None:
    used = {m.group(1) for m in INTERPOLATION.finditer(COMPOSE.read_text())}
    documented = env_example()
    assert used and used <= set(documented), used - set(documented)
    text = ENV_EXAMPLE.read_text()
    for name in documented:  # each setting has a comment above it (its block or its own line)
        before = text[: text.index(f"\n{name}=")]
        assert before.rstrip().splitlines()[-1].startswith(("#", f"{name[:5]}")), name
    with pytest.raises(ValueError, match="POSTGRES_PASSWORD"):  # the password is required, not defaulted
        interpolate(
            yaml.safe_load(COMPOSE.read_text()),
            {k: v for k, v in documented.items() if k != "POSTGRES_PASSWORD"},
        )


def test_dockerfile_is_multi_stage_pinned_and_non_root() -> None:
    text = DOCKERFILE.read_text()
    base = re.search(r"^ARG PYTHON_IMAGE=(\S+)$", text, re.M)
    assert base and re.fullmatch(r"python:3\.11\.\d+-slim-bookworm", base.group(1))
    stages = re.findall(r"^FROM (\S+) AS (\w+)$", text, re.M)
    assert [name for _, name in stages] == ["build", "runtime"] and all(
        img == "${PYTHON_IMAGE}" for img, _ in stages
    )
    runtime = text.split("AS runtime", 1)[1]
    user = re.findall(r"^USER (\S+)$", runtime, re.M)
    assert user and user[-1] not in ("root", "0")
    assert (
        "COPY --from=build /opt/venv" in runtime and "HEALTHCHECK" in runtime and "/api/v1/health" in runtime
    )
    ignored = (REPO / ".dockerignore").read_text().split()
    assert {".git", ".venv", ".env", "data"} <= set(ignored)


# --- the containers' commands as local processes ---------------------------------------------------


def _localise(argv: list[str], mapping: dict[str, str]) -> list[str]:
    out = []
    for arg in argv:
        for old, new in mapping.items():
            arg = arg.replace(old, new)
        out.append(arg)
    # The image's PATH has the venv's bin first; here that is this interpreter's bin.
    out[0] = str(BIN / out[0])
    return out


@pytest.fixture()
def stack(tmp_path: Path) -> Iterator[dict[str, Any]]:
    s = resolved_compose()["services"]
    procs: list[Proc] = []
    pg = PostgresCluster().start()
    try:
        pg_env = _environment(s["postgres"])
        pg_host = pg.create_owned_database(pg_env["POSTGRES_USER"], pg_env["POSTGRES_DB"])
        sched_port, app_port, dash_port = free_port(), free_port(), free_port()
        data = tmp_path / "data"  # the shared xcski-data volume
        data.mkdir()
        mapping = {
            "0.0.0.0": "127.0.0.1",
            "scheduler:8786": f"127.0.0.1:{sched_port}",
            "8786": str(sched_port),
            ":8787": f"127.0.0.1:{dash_port}",
            "8000": str(app_port),
            "postgres:5432": pg_host,
            "/data": str(data),
        }
        base = {k: v for k, v in os.environ.items() if not k.startswith(("XCSKI_", "DASK_"))}

        def start(name: str) -> Proc:
            env = {**base, **{k: _localise(["x", v], mapping)[1] for k, v in _environment(s[name]).items()}}
            proc = Proc(_localise(s[name]["command"], mapping), tmp_path / f"{name}.log", env)
            procs.append(proc)
            return proc

        scheduler = start("scheduler")
        _wait_port(sched_port, scheduler.proc, scheduler.log)
        start("worker")
        cluster = DaskCluster(tmp_path / "dask-client")
        cluster.address = f"tcp://127.0.0.1:{sched_port}"
        n = int(env_example()["XCSKI_WORKER_PROCESSES"])
        cluster.wait_workers(n)
        app = start("app")
        url = f"http://127.0.0.1:{app_port}"
        wait_health(url, app.proc, app.log)
        yield {"url": url, "app": app, "log": app.log, "workers": n}
    finally:
        for proc in reversed(procs):
            proc.stop()
        pg.stop()


def test_the_containers_commands_run_a_job_end_to_end(stack: dict[str, Any], tmp_path: Path) -> None:
    # The app printed the generated first-admin password (XCSKI_ADMIN_PASSWORD is empty in .env.example).
    printed = re.search(r"first admin: (\S+) / (.+?)  \(shown once", stack["log"].read_text())
    assert printed and printed.group(1) == env_example()["XCSKI_ADMIN_EMAIL"]
    with httpx.Client(base_url=stack["url"], timeout=30) as c:
        r = c.post("/api/v1/auth/login", json={"email": printed.group(1), "password": printed.group(2)})
        assert r.status_code == 200, r.text
        h = {"Authorization": f"Bearer {r.json()['token']}"}
        a = c.post("/api/v1/athletes", json={"name": "Compose"}, headers=h).json()
        sid = c.post(
            "/api/v1/sessions", json={"athlete_id": a["id"], "date": "2026-02-02"}, headers=h
        ).json()["id"]
        truth = synthetic.pole_session(n_cycles=8, rate=500.0, seed=11)
        readers.write_imu_csv(tmp_path / "grip.csv", truth.grip.time, truth.grip.acc, truth.grip.gyro)
        up = c.post(
            f"/api/v1/sessions/{sid}/trials",
            files={"file": ("grip.csv", (tmp_path / "grip.csv").read_bytes())},
            headers=h,
        )
        assert up.status_code == 201, up.text
        jobs = [
            c.post(
                "/api/v1/jobs", json={"kind": "selftest", "params": {"steps": 4, "seconds": 0.5}}, headers=h
            ),
            c.post(
                "/api/v1/jobs",
                json={
                    "kind": "pole_analysis",
                    "trial_ids": [up.json()["id"]],
                    "params": {"pole_length": truth.pole_length},
                },
                headers=h,
            ),
        ]
        for r in jobs:
            assert r.status_code == 202, r.text
            job = wait_job(c, h, r.json()["id"], timeout=180)
            assert job["status"] == "succeeded", job
        # The worker read the upload from, and wrote the result arrays to, the shared data volume.
        art = c.get(f"/api/v1/jobs/{jobs[1].json()['id']}/artifact", headers=h)
        assert art.status_code == 200 and art.content[:2] == b"PK"  # an .npz is a zip archive
        # ... and the app ran nothing itself: under `xcski serve` are its web processes
        # (XCSKI_WEB_WORKERS, 2 by default) and no local process pool under any of them.
        def own(p: psutil.Process) -> list[psutil.Process]:
            return [q for q in p.children() if "resource_tracker" not in " ".join(q.cmdline())]

        web = own(psutil.Process(stack["app"].proc.pid))
        assert len(web) == 2, web
        assert [q for p in web for q in own(p)] == []

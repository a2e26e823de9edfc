# XC Ski Lab — the two set-up commands are `make run` and `make test` (see README.md).
SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
EXTRAS_RUN := scale
EXTRAS_TEST := test,scale

.PHONY: run test test-postgres lint bench bench-full fuzz install install-test clean-data help

help:
	@echo "make run        install into .venv, migrate, load the demo, serve http://127.0.0.1:8000"
	@echo "make test       install test dependencies (Chromium, PostgreSQL via apt when missing), run all tests"
	@echo "make test-postgres  only the second pass: store/API/job tests on a throw-away PostgreSQL"
	@echo "make lint       ruff and mypy"
	@echo "make bench      benchmarks against peer libraries (--quick); make bench-full for full sizes"
	@echo "make fuzz       long fuzzing of the importers"

$(VENV)/bin/python:
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip

# Re-install whenever the pinned dependencies change.
$(VENV)/.run-installed: backend/pyproject.toml | $(VENV)/bin/python
	$(PIP) install --quiet -e "backend[$(EXTRAS_RUN)]" --config-settings editable_mode=compat
	touch $@

$(VENV)/.test-installed: backend/pyproject.toml | $(VENV)/bin/python
	$(PIP) install --quiet -e "backend[$(EXTRAS_TEST)]" --config-settings editable_mode=compat
	touch $@

$(VENV)/.bench-installed: backend/pyproject.toml | $(VENV)/bin/python
	$(PIP) install --quiet -e "backend[$(EXTRAS_TEST),bench]" --config-settings editable_mode=compat
	touch $@

install: $(VENV)/.run-installed
install-test: $(VENV)/.test-installed

run: $(VENV)/.run-installed
	$(VENV)/bin/xcski serve --demo-if-empty

# Second pass of `make test`: what depends on the database, again, against a throw-away PostgreSQL
# 15 cluster (scripts/with-postgres.sh): the store (migrations, delete services), the job queue and
# its runs (claims under SKIP LOCKED, re-queues, run ownership), and the API modules whose answers
# rest on queries, transactions and locks (accounts and tokens, constraints and 422s, CRUD and
# deletes, concurrent writers, team isolation, the jobs routes, job ownership, the read path,
# uploads, baselines and evolution). Left out, because the database changes nothing in them: the
# engine jobs (simulation, sweep, poles, previews, parameter checks), the web-process supervisor
# and security headers, the CLI and demo (they assert the SQLite file they create), the worker
# warm-up, the schemathesis run over the OpenAPI, the 300 MB / over-limit upload streams, the
# self-contained report and the process-pool worker kill (the same queue calls run in the restart
# test).
PG_TESTS := tests/store tests/jobs \
  tests/api/test_auth.py tests/api/test_bad_input.py tests/api/test_crud.py \
  tests/api/test_hostile_and_concurrent.py tests/api/test_isolation.py tests/api/test_jobs.py \
  tests/api/test_job_owners.py tests/api/test_read_path.py tests/api/test_uploads.py \
  tests/api/test_baselines.py
PG_DESELECT := \
  --deselect tests/jobs/test_warmup.py::test_warm_up_loads_every_job_kind_without_error \
  --deselect tests/api/test_uploads.py::test_300_mb_upload_streams_with_flat_memory \
  --deselect tests/api/test_uploads.py::test_upload_over_the_limit_is_413 \
  --deselect tests/api/test_baselines.py::test_session_report_is_self_contained_and_escapes_user_text \
  --deselect tests/api/test_jobs.py::test_worker_killed_mid_job_is_requeued_and_finishes

# Processes per pass (pytest-xdist). A test file runs whole in one process (--dist loadfile), so a
# module's live server starts once; on a PostgreSQL pass each process gets its own database
# (tests/conftest.py). Most of the suite waits on servers, browsers and jobs, so two processes
# overlap that waiting even on two cores. TEST_JOBS=1 runs the tests one after another.
TEST_JOBS ?= 2
PYTEST_PAR := $(if $(filter 1,$(TEST_JOBS)),,-n $(TEST_JOBS) --dist loadfile)

test: $(VENV)/.test-installed
	bash scripts/test-system-deps.sh
	$(VENV)/bin/pytest $(PYTEST_PAR)
	bash scripts/with-postgres.sh $(VENV)/bin/pytest -q $(PYTEST_PAR) $(PG_TESTS) $(PG_DESELECT)

# Only the PostgreSQL pass (needs the PostgreSQL server package: scripts/test-system-deps.sh).
test-postgres: $(VENV)/.test-installed
	bash scripts/with-postgres.sh $(VENV)/bin/pytest -q $(PYTEST_PAR) $(PG_TESTS) $(PG_DESELECT)

# ruff, then mypy over backend/xcski ([tool.mypy] in backend/pyproject.toml; 0 errors expected).
lint: $(VENV)/.test-installed
	$(VENV)/bin/ruff check --config backend/pyproject.toml backend tests benchmarks
	$(VENV)/bin/mypy --config-file backend/pyproject.toml backend/xcski

bench: $(VENV)/.bench-installed
	@mkdir -p benchmarks/results
	@set -e; for b in benchmarks/*_bench.py benchmarks/api_load.py; do \
	  [ -f "$$b" ] || continue; echo "== $$b"; \
	  $(PY) "$$b" --quick --json "benchmarks/results/$$(basename $$b .py).json"; done

bench-full: $(VENV)/.bench-installed
	@mkdir -p benchmarks/results
	@set -e; for b in benchmarks/*_bench.py benchmarks/api_load.py; do \
	  [ -f "$$b" ] || continue; echo "== $$b"; \
	  $(PY) "$$b" --json "benchmarks/results/$$(basename $$b .py).json"; done

fuzz: $(VENV)/.test-installed
	XCSKI_FUZZ_SECONDS=$${XCSKI_FUZZ_SECONDS:-600} $(VENV)/bin/pytest -m fuzz tests/io -q

clean-data:
	rm -rf data

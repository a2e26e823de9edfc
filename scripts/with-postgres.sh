#!/usr/bin/env bash
# Run a command against a throw-away PostgreSQL cluster:
#
#   scripts/with-postgres.sh CMD [ARGS...]
#
# initdb + pg_ctl in a temporary directory on a free loopback port, one database `xcski_test`, then CMD
# runs with XCSKI_TEST_DATABASE_URL (and PG_URL) exported; the cluster and its directory are removed
# whatever CMD's outcome, and CMD's exit status is returned.
#
# initdb refuses to run as root, so as root the cluster belongs to the `postgres` user (created by
# Debian's package) and the temp dir is handed over to it; as any other user it runs as that user.
# Authentication is `trust` on loopback only: the cluster lives for one test run and listens on
# 127.0.0.1, no socket outside the temp dir.
set -euo pipefail

if [ $# -eq 0 ]; then
  echo "usage: $0 CMD [ARGS...]" >&2
  exit 2
fi

bindir=""
for d in /usr/lib/postgresql/*/bin; do
  [ -x "$d/initdb" ] && bindir="$d"
done
if [ -z "$bindir" ]; then
  echo "PostgreSQL server binaries not found (/usr/lib/postgresql/*/bin/initdb); run scripts/test-system-deps.sh" >&2
  exit 1
fi

port="${XCSKI_PG_PORT:-$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')}"
tmp="$(mktemp -d "${TMPDIR:-/tmp}/xcski-pg.XXXXXX")"
pgdata="$tmp/data"

as_owner=()
if [ "$(id -u)" = 0 ]; then
  if ! id postgres >/dev/null 2>&1; then
    echo "running as root but there is no 'postgres' user to own the cluster" >&2
    exit 1
  fi
  chown postgres: "$tmp"
  chmod 700 "$tmp"
  as_owner=(runuser -u postgres --)
fi

cleanup() {
  "${as_owner[@]}" "$bindir/pg_ctl" -D "$pgdata" -m immediate -w stop >/dev/null 2>&1 || true
  rm -rf "$tmp"
}
trap cleanup EXIT INT TERM

"${as_owner[@]}" "$bindir/initdb" -D "$pgdata" -U postgres -A trust -E UTF8 --locale=C.UTF-8 >"$tmp/initdb.log" 2>&1 \
  || { cat "$tmp/initdb.log" >&2; exit 1; }
# fsync off: a throw-away cluster need not survive a power cut, and tests recreate the schema per test.
"${as_owner[@]}" "$bindir/pg_ctl" -D "$pgdata" -l "$tmp/server.log" -w -t 60 \
  -o "-p $port -c listen_addresses=127.0.0.1 -k $tmp -c fsync=off -c synchronous_commit=off -c full_page_writes=off -c max_connections=200" \
  start >/dev/null || { cat "$tmp/server.log" >&2; exit 1; }
"${as_owner[@]}" "$bindir/createdb" -h 127.0.0.1 -p "$port" -U postgres xcski_test

export XCSKI_TEST_DATABASE_URL="postgresql+psycopg://postgres@127.0.0.1:$port/xcski_test"
export PG_URL="$XCSKI_TEST_DATABASE_URL"
export XCSKI_PG_BINDIR="$bindir"
echo "PostgreSQL $("$bindir/postgres" --version | awk '{print $3}') on 127.0.0.1:$port (throw-away, $tmp)" >&2

set +e
"$@"
status=$?
set -e
exit $status

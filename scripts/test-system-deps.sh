#!/usr/bin/env bash
# System packages the test suite needs: Debian's Chromium (browser tests) and PostgreSQL 15 (the store,
# API and job tests run a second time against a throw-away cluster). Installed only when missing.
set -euo pipefail
need=()
[ -x /usr/bin/chromium ] || need+=(chromium)
ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1 || need+=(postgresql)
if [ ${#need[@]} -gt 0 ]; then
  if [ "$(id -u)" != 0 ]; then
    echo "missing system packages: ${need[*]} (run as root or install them with apt-get)" >&2
    exit 1
  fi
  echo "installing ${need[*]} from Debian's packages"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
fi
# axe-core (accessibility rules) for the browser tests, test-only: into tests/.axe (git-ignored).
if [ ! -f tests/.axe/node_modules/axe-core/axe.min.js ] && command -v npm >/dev/null; then
  npm install --no-audit --no-fund --silent --prefix tests/.axe axe-core@4.14.1 >/dev/null
fi

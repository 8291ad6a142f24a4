#!/usr/bin/env bash
# yadecal set-up and entry point, idempotent, for a fresh Debian 12 machine (as root) or this one.
#
#   bash setup.sh demo   # install what is missing, then calibrate the built-in red sandstone case on YADE
#   bash setup.sh test   # install what is missing, then run the test suite (real YADE and LIGGGHTS runs)
#   bash setup.sh install
#
# Installs, only when missing: Debian's python3 + venv, yade (2023.02a), liggghts (3.8.0) and
# chromium (the report is checked in a headless browser);
# then a virtual environment .venv with yadecal and its Python dependencies from PyPI.
set -euo pipefail
cd "$(dirname "$0")"
here=$(pwd)

log() { printf '[setup] %s\n' "$*" >&2; }

apt_missing=()
[ -x /usr/bin/python3 ] || apt_missing+=(python3)
{ [ -x /usr/bin/python3 ] && /usr/bin/python3 -c 'import venv, ensurepip' 2>/dev/null; } || apt_missing+=(python3-venv python3-pip)
command -v yade >/dev/null 2>&1 || apt_missing+=(yade)
command -v liggghts >/dev/null 2>&1 || apt_missing+=(liggghts)
command -v chromium >/dev/null 2>&1 || apt_missing+=(chromium)   # headless browser: tests/test_report.py
if [ ${#apt_missing[@]} -gt 0 ]; then
    log "installing Debian packages: ${apt_missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq "${apt_missing[@]}" >/dev/null
fi

# The project's own Python environment, kept apart from the python YADE embeds.
venv="$here/.venv"
stamp="$venv/.yadecal-installed"
want=$(sha256sum pyproject.toml | cut -c1-16)
if [ ! -x "$venv/bin/python" ]; then
    log "creating $venv"
    /usr/bin/python3 -m venv "$venv"
fi
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
    log "installing yadecal and its dependencies into $venv"
    "$venv/bin/python" -m pip install -q --upgrade pip
    "$venv/bin/python" -m pip install -q -e ".[test,dask]"
    echo "$want" > "$stamp"
fi

cmd=${1:-install}
shift || true
case "$cmd" in
    install) log "ready: $venv/bin/yadecal --help" ;;
    demo)    exec "$venv/bin/python" workflows/calibrate_red_sandstone.py "$@" ;;
    test)    exec "$venv/bin/python" -m pytest -q "$@" ;;      # testpaths = tests (pyproject)
    *)       echo "usage: bash setup.sh [install|demo|test]" >&2; exit 2 ;;
esac

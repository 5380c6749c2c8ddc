#!/usr/bin/env bash
# Quick start on a fresh Debian machine (as root, or with sudo rights):
#   ./dev.sh run     set up, then run the default scene
#   ./dev.sh test    set up, then run the test suite
# Setting up again is fast (a stamp records what was installed) and safe.
set -euo pipefail
cd "$(dirname "$0")"

BASE_PYTHON=${BASE_PYTHON:-python3}
VENV=.venv
PYTHON=$VENV/bin/python
STAMP=$VENV/.setup-stamp

apt_install() {
    echo "setup: apt-get install $*" >&2
    [ -n "${APT_UPDATED:-}" ] || { apt-get update -qq; APT_UPDATED=1; }
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$@" >/dev/null
}

setup() {
    local want
    want="$(sha256sum pyproject.toml dev.sh | sha256sum | cut -c1-16)"
    if [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$want" ] && $PYTHON -c 'import coupler, numba, h5py, pydantic, pytest' 2>/dev/null; then
        return 0
    fi
    command -v "$BASE_PYTHON" >/dev/null || apt_install python3
    if [ ! -x "$PYTHON" ]; then
        # Debian's own python3 needs python3-venv for this (and refuses system-wide pip installs)
        "$BASE_PYTHON" -m venv "$VENV" 2>/dev/null || { rm -rf "$VENV"; apt_install python3-venv; "$BASE_PYTHON" -m venv "$VENV"; }
    fi
    echo "setup: installing the package and its dependencies into $VENV" >&2
    $PYTHON -m pip install -q --disable-pip-version-check -e ".[test]"
    echo "$want" > "$STAMP"
}

cmd=${1:-}
shift || true
case "$cmd" in
    setup) setup ;;
    run)
        setup
        exec $PYTHON -m coupler.cli run "${@:-pile}" ;;
    test)
        setup
        exec $PYTHON -m pytest "$@" ;;
    *)
        echo "usage: ./dev.sh run [SCENE] | test [PYTEST ARGS] | setup" >&2
        exit 2 ;;
esac

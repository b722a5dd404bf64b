#!/usr/bin/env bash
# One-command set-up. `scripts/setup.sh run` installs everything and plans the
# default drilling & cutting task; `scripts/setup.sh test` installs the test
# extras and runs the test suite. Needs Python 3.11 with pip; installs Debian's
# libosmesa6 (headless MuJoCo rendering) when it is missing and apt is usable.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! ldconfig -p 2>/dev/null | grep -q libOSMesa; then
  if command -v apt-get >/dev/null && [ "$(id -u)" = 0 ]; then
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libosmesa6) >/dev/null
  else
    echo "setup: libosmesa6 is missing (sudo apt-get install libosmesa6); MuJoCo rendering will fail" >&2
  fi
fi
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
case "${1:-run}" in
  run)
    # (PYTHONWARNINGS: setuptools' notice on every editable install is not for users)
    PYTHONWARNINGS=ignore .venv/bin/python -m pip install -q -e .
    # the default drilling & cutting task: stable sequence and in-the-air regrasp
    # motions (extra arguments go to `forceplan plan`, e.g. --no-motion for layer 1 only)
    .venv/bin/forceplan plan "${@:2}"
    ;;
  test)
    PYTHONWARNINGS=ignore .venv/bin/python -m pip install -q -e '.[test]'
    .venv/bin/python -m pytest "${@:2}"
    ;;
  *) echo "usage: scripts/setup.sh run|test [args]" >&2; exit 2 ;;
esac

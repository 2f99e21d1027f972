#!/usr/bin/env bash
# Install par4_pino into ./.venv and run it.
#
#   bash scripts/quickstart.sh run    install (pip install -e .) and run the main job
#   bash scripts/quickstart.sh test   install with the test extras and run the whole test suite
#
# Extra arguments go to the main job (run) or to pytest (test). Environment:
#   PYTHON          interpreter that creates the venv (default python3)
#   PAR4_VENV       the venv's directory (default .venv in the checkout)
#   PAR4_CACHE_DIR  where compiled model libraries are cached (default ~/.cache/par4_pino/codegen)
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."
PYTHON=${PYTHON:-python3}
VENV=${PAR4_VENV:-.venv}

usage() {
  echo "usage: bash scripts/quickstart.sh run|test [ARGS...]" >&2
  exit 2
}

# The main job, run by 'quickstart.sh run' with the venv's bin first on PATH.
main_job() { par4 reproduce --out results "$@"; }

install() {
  if [ ! -x "$VENV/bin/python" ]; then
    echo "quickstart: creating $VENV with $PYTHON" >&2
    "$PYTHON" -m venv "$VENV"
  fi
  # pip's own progress (what it collects, downloads and installs) stays visible: a first
  # install fetches a few hundred MB (casadi, pin, mujoco, ...) and should not look hung.
  echo "quickstart: pip install -e '$1' (pip's progress follows)" >&2
  start=$(date +%s)
  "$VENV/bin/python" -m pip install --disable-pip-version-check -e "$1" >&2
  echo "quickstart: installed in $(($(date +%s) - start)) s" >&2
  PATH="$(cd "$VENV/bin" && pwd):$PATH"  # PAR4_VENV may be relative or absolute
  export PATH
  if [ -n "${PAR4_CACHE_DIR:-}" ]; then
    mkdir -p "$PAR4_CACHE_DIR"
    export PAR4_CACHE_DIR
    echo "quickstart: compiled-model cache in $PAR4_CACHE_DIR" >&2
  fi
}

mode=${1:-}
[ $# -gt 0 ] && shift
case "$mode" in
  run)
    install .
    main_job "$@"
    ;;
  test)
    install ".[test]"
    status=0
    "$VENV/bin/python" -m pytest "$@" || status=$?
    if [ "$status" -eq 5 ]; then
      echo "quickstart: pytest collected no tests: that is a failure" >&2
    fi
    exit "$status"
    ;;
  *)
    usage
    ;;
esac

#!/usr/bin/env bash
# Idempotent setup: a Python 3.11 venv with the pinned dependencies (requirements.lock),
# then `colcon build` of the four packages. Each half is skipped when its inputs did not
# change since the last successful run, so a second call takes a second or two.
#   tools/setup.sh            set up or update as needed
#   tools/setup.sh --force    reinstall the dependencies and rebuild
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
VENV=${EHA_VENV:-$ROOT/.venv}
FORCE=0
[ "${1:-}" = "--force" ] && FORCE=1
log() { echo "[eha setup] $*" >&2; }

find_python() {
  for cand in "${EHA_PYTHON:-}" python3.11 python3; do
    [ -n "$cand" ] || continue
    if command -v "$cand" >/dev/null 2>&1 &&
       "$cand" -c 'import sys; sys.exit(0 if sys.version_info[:2] == (3, 11) else 1)' 2>/dev/null; then
      command -v "$cand"; return 0
    fi
  done
  return 1
}

# 1. The venv (Python 3.11: the ROS 2 Jazzy wheels are built for it).
if [ ! -x "$VENV/bin/python" ]; then
  PY=$(find_python) || {
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
      log "installing python3 and python3-venv with apt-get"
      apt-get update -qq && apt-get install -y -qq python3 python3-venv python3-dev >/dev/null
      PY=$(find_python)
    else
      log "Python 3.11 not found: install python3.11 and python3.11-venv (Debian 12: apt-get install python3-venv)"; exit 1
    fi
  }
  log "creating venv $VENV with $PY"
  "$PY" -m venv "$VENV" || {
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
      apt-get update -qq && apt-get install -y -qq python3-venv >/dev/null && "$PY" -m venv "$VENV"
    else exit 1; fi
  }
fi

# (the checks below fork as little as they can: each fork is 1-3 ms of every ./eha command)
hash_of() { local h; h=$(cat "$@" 2>/dev/null | sha256sum); echo "${h:0:32}"; }
# the content of a file, or nothing when it is absent
read_file() { if [ -f "$1" ]; then echo "$(<"$1")"; fi; }

# 2. Pinned dependencies.
deps_hash=$(hash_of "$ROOT/requirements.lock")
if [ "$FORCE" = 1 ] || [ "$(read_file "$VENV/.eha-deps")" != "$deps_hash" ]; then
  log "installing pinned dependencies (requirements.lock)"
  pipq() { "$VENV/bin/python" -m pip install -q --disable-pip-version-check "$@" 2>&1 |
           { grep -v "^WARNING: Location .* is ignored" || true; }; return "${PIPESTATUS[0]}"; }
  pipq -r "$ROOT/requirements.lock"
  echo "$deps_hash" > "$VENV/.eha-deps"
fi

# 3. colcon build. With --symlink-install the Python sources are used in place, so the build
# only has to run again when a file is added or removed, or a package.xml, setup.py,
# setup.cfg, config or launch file changes.
build_inputs() {
  (cd "$ROOT" && find src -type f ! -path '*/__pycache__/*' ! -name '*.pyc' | LC_ALL=C sort
   cd "$ROOT" && find src -type f ! -path '*/__pycache__/*' \( -name package.xml -o -name setup.py \
     -o -name setup.cfg -o -path '*/config/*' -o -path '*/launch/*' -o -path '*/resource/*' \) | LC_ALL=C sort | xargs cat)
}
build_hash=$(build_inputs | sha256sum)
build_hash=${build_hash:0:32}
if [ "$FORCE" = 1 ] || [ ! -f "$ROOT/install/setup.bash" ] || [ "$(read_file "$ROOT/install/.eha-build")" != "$build_hash" ]; then
  log "colcon build"
  mkdir -p "$ROOT/log"
  (
    cd "$ROOT"
    export PATH="$VENV/bin:$PATH" AMENT_PREFIX_PATH="$VENV" COLCON_HOME="$ROOT/.colcon"
    "$VENV/bin/colcon" --log-base "$ROOT/log" build --base-paths src --symlink-install \
      --event-handlers console_direct- summary- >"$ROOT/log/colcon-build.txt" 2>&1 ||
      { cat "$ROOT/log/colcon-build.txt" >&2; exit 1; }
  )
  echo "$build_hash" > "$ROOT/install/.eha-build"
fi

# 4. Byte-compiled sources (issue 21): the packages run from src/ in place, and a shell with
# PYTHONDONTWRITEBYTECODE=1 never writes their .pyc, so every start compiled ~60 modules
# from source (0.07 s of CPU). compileall writes them regardless of that variable, for the
# sources changed since the last pass (all of them the first time). The .pyc are
# checked-hash: Python compares them with a hash of the source at each import and compiles
# the source instead when it changed, so a stale .pyc never runs (whatever the time stamps).
pyc_stamp="$ROOT/install/.eha-pyc"
if [ "$FORCE" = 1 ] || [ ! -f "$pyc_stamp" ]; then
  newer=()
else
  newer=(-newer "$pyc_stamp")
fi
# the packages' modules (src/<package>/<package>/...), not setup.py or the launch files (the
# build's inputs: no __pycache__ beside those)
changed=$(cd "$ROOT" && find src -mindepth 3 -name '*.py' ! -path 'src/*/launch/*' \
  ! -path '*/__pycache__/*' ${newer[@]+"${newer[@]}"})
if [ -n "$changed" ]; then
  touch "$pyc_stamp"          # before compiling: a file edited meanwhile is newer than it
  # shellcheck disable=SC2086  # one path a line, none with blanks (src/<package>/...)
  (cd "$ROOT" && IFS=$'\n' && "$VENV/bin/python" -m compileall -q \
     --invalidation-mode checked-hash $changed >/dev/null) ||
    log "byte-compiling the sources failed (they still run, compiled at each start)"
fi

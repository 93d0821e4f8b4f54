# shellcheck shell=bash
# Environment of piezo_force_control: source it from bash, from any directory.
#
#     source scripts/env.sh
#
# - creates (or reuses) the virtual environment <repo>/.venv (override: PFC_VENV=/path);
#   the Python that creates it is $PYTHON, else python3 (3.11 or 3.12; Jazzy uses 3.12);
# - installs requirements.txt into it only when that file (or the Python) changed: a
#   sha256 stamp is kept in .venv/.requirements.sha256; with uv (the version pinned there),
#   falling back to pip when uv cannot be installed or fails;
# - installs this package NON-editable (`pip install --no-deps --force-reinstall .`), every
#   time, so the console scripts (.venv/bin/demo, ...) and the data_files (.venv/share/...)
#   are those of the current source tree; setuptools' build/ and *.egg-info go to a
#   temporary directory, not into the source tree;
# - links each console script into .venv/lib/piezo_force_control/, where `ros2 run` and
#   `ros2 launch` look for the package's executables;
# - exports PATH (venv first), VIRTUAL_ENV, AMENT_PREFIX_PATH (venv prepended, so
#   ament_index_python finds share/piezo_force_control), ROS_LOG_DIR (default
#   <repo>/build/ros_log instead of ~/.ros/log), ROS_AUTOMATIC_DISCOVERY_RANGE (default
#   LOCALHOST) and ROS_DOMAIN_ID: when it is not set, one derived from the shell's process
#   id, 1 + $$ % 101 (range 1..101), so that parallel runs on one machine rarely see each
#   other's nodes (two concurrent runs collide with a chance of about 1 in 101: export
#   distinct ids to rule it out); export ROS_DOMAIN_ID yourself to join nodes started from
#   another shell;
# - exports PFC_ROOT (the repository) and PFC_VENV.
#
# Works with callers that use `set -euo pipefail`; on failure it prints the reason and
# returns non-zero (which ends a `set -e` caller). Concurrent setups of one venv are
# serialised with flock.

_pfc_env_log() {
    printf 'env.sh: %s\n' "$*" >&2
}

_pfc_env_setup() {
    local root venv req py stamp_file want have lock_fd tmp rc
    root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)" || return 1
    venv="${PFC_VENV:-$root/.venv}"
    req="$root/requirements.txt"
    py="${PYTHON:-python3}"
    stamp_file="$venv/.requirements.sha256"

    if [ ! -f "$req" ]; then
        _pfc_env_log "missing $req"
        return 1
    fi
    mkdir -p "$root/build" || return 1
    [ -e "$root/build/COLCON_IGNORE" ] || : >"$root/build/COLCON_IGNORE" || return 1

    # One setup at a time per repository (parallel test runs share the venv).
    lock_fd=''
    if command -v flock >/dev/null 2>&1; then
        exec {lock_fd}>"$root/build/.env.lock" || return 1
        flock "$lock_fd" || return 1
    fi

    rc=0
    _pfc_env_setup_locked "$root" "$venv" "$req" "$py" "$stamp_file" || rc=$?

    if [ -n "$lock_fd" ]; then
        exec {lock_fd}>&-
    fi
    [ "$rc" -eq 0 ] || return "$rc"

    export PFC_ROOT="$root"
    export PFC_VENV="$venv"
    export VIRTUAL_ENV="$venv"
    case ":${PATH:-}:" in
        *":$venv/bin:"*) ;;
        *) export PATH="$venv/bin${PATH:+:$PATH}" ;;
    esac
    case ":${AMENT_PREFIX_PATH:-}:" in
        *":$venv:"*) ;;
        *) export AMENT_PREFIX_PATH="$venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
    esac
    export ROS_LOG_DIR="${ROS_LOG_DIR:-$root/build/ros_log}"
    mkdir -p "$ROS_LOG_DIR" || return 1
    export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
    if [ -z "${ROS_DOMAIN_ID:-}" ]; then
        export ROS_DOMAIN_ID="$((1 + $$ % 101))"
    fi
    hash -r 2>/dev/null || true
    return 0
}

# requirements.txt with uv (the version its `uv==` line pins, installed by pip into the venv):
# the same pinned packages, byte-compiled as pip does, in a third of pip's time. Returns
# non-zero (and the caller falls back to pip) when uv cannot be had or cannot install them.
_pfc_env_install_with_uv() {
    local venv="$1" req="$2" pin
    pin="$(grep -E '^uv==' "$req" | head -n 1)"
    [ -n "$pin" ] || return 1
    _pfc_env_log "installing requirements.txt into $venv with $pin (from scratch: about 30 s)"
    "$venv/bin/python" -m pip install -q "$pin" || return 1
    UV_PYTHON_DOWNLOADS=never "$venv/bin/uv" pip install -q --python "$venv/bin/python" \
        --compile-bytecode -r "$req" || {
        _pfc_env_log "uv pip install failed: falling back to pip"
        return 1
    }
}

_pfc_env_setup_locked() {
    local root="$1" venv="$2" req="$3" py="$4" stamp_file="$5"
    local want have tmp pyver

    export PIP_DISABLE_PIP_VERSION_CHECK=1
    export PIP_NO_INPUT=1

    # (Re)create the venv when it is missing or its interpreter no longer runs.
    if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c 'import sys' >/dev/null 2>&1; then
        if ! command -v "$py" >/dev/null 2>&1; then
            _pfc_env_log "no '$py' on PATH (set PYTHON=/path/to/python3.12)"
            return 1
        fi
        if ! "$py" -c 'import sys; sys.exit(sys.version_info < (3, 10))'; then
            _pfc_env_log "$py is older than 3.10"
            return 1
        fi
        _pfc_env_log "creating $venv with $("$py" -V 2>&1)"
        rm -rf "$venv"
        "$py" -m venv "$venv" || { _pfc_env_log "python -m venv failed"; return 1; }
    fi

    # colcon must not crawl the venv (its share/ holds this package's package.xml).
    [ -e "$venv/COLCON_IGNORE" ] || : >"$venv/COLCON_IGNORE" || return 1

    # Requirements: only when requirements.txt or the interpreter changed.
    pyver="$("$venv/bin/python" -c 'import sys; print(sys.version)')" || return 1
    want="$( { cat "$req"; printf '%s\n' "$pyver"; } | sha256sum | cut -d' ' -f1)" || return 1
    have="$(cat "$stamp_file" 2>/dev/null || true)"
    if [ "$want" != "$have" ]; then
        rm -f "$stamp_file"
        if ! _pfc_env_install_with_uv "$venv" "$req"; then
            _pfc_env_log "installing requirements.txt into $venv with pip (about 1 min)"
            if ! "$venv/bin/python" -m pip install -q -r "$req"; then
                _pfc_env_log "pip install -r requirements.txt failed"
                return 1
            fi
        fi
        printf '%s\n' "$want" >"$stamp_file" || return 1
    fi

    # The package itself, non-editable, from the current source tree. DIST_EXTRA_CONFIG
    # moves setuptools' build/ and egg-info out of the source tree, so no stale build/lib
    # leaks into the wheel and parallel runs do not share a build directory.
    tmp="$(mktemp -d "${TMPDIR:-/tmp}/pfc-pip.XXXXXX")" || return 1
    printf '[build]\nbuild_base = %s/build\n[egg_info]\negg_base = %s\n' "$tmp" "$tmp" \
        >"$tmp/setup-extra.cfg"
    if ! (cd "$root" && DIST_EXTRA_CONFIG="$tmp/setup-extra.cfg" \
            "$venv/bin/python" -m pip install -q --no-deps --force-reinstall \
            --no-build-isolation .); then
        rm -rf "$tmp"
        _pfc_env_log "pip install . (piezo_force_control) failed"
        return 1
    fi
    rm -rf "$tmp"

    # `ros2 run` / `ros2 launch` look for a package's executables in <prefix>/lib/<package>/
    # (where colcon puts them, setup.cfg's script_dir); pip's wheel install ignores that and
    # puts the console scripts in bin/ only: link each of them there too.
    local libexec="$venv/lib/piezo_force_control" name names
    names="$("$venv/bin/python" -c 'from importlib.metadata import distribution
print(" ".join(sorted(e.name for e in distribution("piezo_force_control").entry_points
                      if e.group == "console_scripts")))')" || return 1
    rm -rf "$libexec" && mkdir -p "$libexec" || return 1
    for name in $names; do
        ln -s "../../bin/$name" "$libexec/$name" || return 1
    done
    return 0
}

_pfc_env_setup || {
    _pfc_env_rc=$?
    _pfc_env_log "setup failed"
    unset -f _pfc_env_setup _pfc_env_setup_locked _pfc_env_install_with_uv _pfc_env_log
    return "$_pfc_env_rc" 2>/dev/null || exit "$_pfc_env_rc"
}
unset -f _pfc_env_setup _pfc_env_setup_locked _pfc_env_install_with_uv _pfc_env_log

#!/usr/bin/env bash
# Sets up .venv (scripts/env.sh) and runs the test suite from the repository root:
#     bash scripts/test.sh [--fast] [pytest args...]   e.g. bash scripts/test.sh -x -k hysteresis
# --fast: the inner-loop tier, the unit and physics tests and the linters, without the tests
# marked slow (whole tunings, identification runs, long simulations), ros (rclpy nodes and
# ROS processes) or build (colcon, pip); pytest.ini lists the markers. CI runs everything.
# pytest.ini's testpaths=test selects test/ when no path is given; -q is added unless a
# verbosity option is passed. The exit code is pytest's:
# 0 all passed, 1 failures, 5 no test collected (an error here too), ...
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd -P)"
# shellcheck source=scripts/env.sh
source "$here/env.sh"
cd "$PFC_ROOT"

# -q unless the caller chose a verbosity (-q -q would drop pytest's summary line).
quiet=(-q)
for arg in "$@"; do
    case "$arg" in
        -q* | -v* | --quiet | --verbose | --verbosity=*) quiet=() ;;
    esac
done

args=()
for arg in "$@"; do
    if [ "$arg" = --fast ]; then
        args+=(-m 'not slow and not ros and not build')
    else
        args+=("$arg")
    fi
done
set -- ${args[@]+"${args[@]}"}

rc=0
python -m pytest ${quiet[@]+"${quiet[@]}"} "$@" || rc=$?
if [ "$rc" -eq 5 ]; then
    echo "test.sh: pytest collected no test (exit 5): counted as a failure" >&2
elif [ "$rc" -ne 0 ]; then
    echo "test.sh: pytest exited with $rc" >&2
fi
exit "$rc"

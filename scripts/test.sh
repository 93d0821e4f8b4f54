#!/usr/bin/env bash
# Sets up .venv (scripts/env.sh) and runs the test suite from the repository root:
#     bash scripts/test.sh [pytest args...]      e.g. bash scripts/test.sh -x -k hysteresis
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

rc=0
python -m pytest ${quiet[@]+"${quiet[@]}"} "$@" || rc=$?
if [ "$rc" -eq 5 ]; then
    echo "test.sh: pytest collected no test (exit 5): counted as a failure" >&2
elif [ "$rc" -ne 0 ]; then
    echo "test.sh: pytest exited with $rc" >&2
fi
exit "$rc"

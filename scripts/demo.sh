#!/usr/bin/env bash
# Sets up .venv (scripts/env.sh) and runs the console script `demo` with the given arguments:
#     bash scripts/demo.sh [demo args...]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd -P)"
# shellcheck source=scripts/env.sh
source "$here/env.sh"

exec demo "$@"

#!/usr/bin/env bash
# Sets up .venv (scripts/env.sh) and runs the console script `demo` with the given arguments:
#     bash scripts/demo.sh [demo args...]
# Until piezo_sim/demo.py exists (setup.py already declares the `demo` entry point, so the
# executable is there but cannot import its module) it falls back to `paper_scenarios`.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd -P)"
# shellcheck source=scripts/env.sh
source "$here/env.sh"

if command -v demo >/dev/null 2>&1 \
        && python -c 'import importlib.util, sys; sys.exit(importlib.util.find_spec("piezo_sim.demo") is None)' \
            >/dev/null 2>&1; then
    exec demo "$@"
fi
echo "demo.sh: console script 'demo' is not available yet; running paper_scenarios" >&2
exec paper_scenarios "$@"

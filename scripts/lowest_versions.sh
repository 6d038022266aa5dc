#!/usr/bin/env bash
# The tests on the lowest versions pyproject.toml allows: a virtual environment in .venv-lowest with each
# requirement ">=X" pinned to "==X.*" (the oldest release line it admits), then the test suite there. Slow (a
# fresh install and a compile of every kernel), so not part of .ci/run:
#   bash scripts/lowest_versions.sh [pytest arguments]
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv-lowest/bin/python ]; then
    "$PY" -m venv .venv-lowest
fi
pins=$(.venv-lowest/bin/python - <<'PYEOF'
import re, sys
try:
    import tomllib
except ImportError:
    import tomli as tomllib
project = tomllib.load(open("pyproject.toml", "rb"))["project"]
reqs = list(project["dependencies"]) + list(project["optional-dependencies"]["dev"])
for req in reqs:
    name, _, marker = req.partition(";")
    if marker.strip() and not eval(marker.replace("python_version", repr(f"{sys.version_info[0]}.{sys.version_info[1]}"))):
        continue
    m = re.fullmatch(r"\s*([A-Za-z0-9_.-]+)\s*>=\s*([0-9.]+)\s*", name)
    if not m:
        sys.exit(f"lowest_versions: cannot pin {req!r} (only NAME>=VERSION requirements are understood)")
    print(f"{m.group(1)}=={m.group(2)}.*")
PYEOF
)
echo "lowest_versions: installing" $pins >&2
# shellcheck disable=SC2086 # one requirement per word
.venv-lowest/bin/python -m pip install -q --disable-pip-version-check $pins
.venv-lowest/bin/python -m pip install -q --disable-pip-version-check --no-deps -e .
.venv-lowest/bin/python -m pip list --disable-pip-version-check 2>/dev/null \
    | grep -i -E "^(numpy|scipy|numba|llvmlite|matplotlib|tomli.w|tqdm|pyarrow|pytest|hypothesis|distributed|dask) " >&2
# the kernels compiled by this numba go to a cache of their own
export SALTATION_CACHE_DIR="${XDG_CACHE_HOME:-$HOME/.cache}/saltation/lowest-versions"
exec .venv-lowest/bin/python -m pytest -q "$@"

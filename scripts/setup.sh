#!/usr/bin/env bash
# Installs what the project needs on a Debian machine: YADE (as root, when missing), a virtual environment
# in .venv with the package and its test dependencies. Safe to run again: it skips what is already there.
set -euo pipefail
cd "$(dirname "$0")/.."
# YADE's packages install beside the Python ones (they are independent): the download and unpacking of each
# wait on the network and the disk, not on each other
apt_pid=""
if ! command -v yade >/dev/null 2>&1; then
    if [ "$(id -u)" = "0" ]; then
        echo "setup: installing YADE from Debian (apt-get install -y yade)" >&2
        (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq yade >/dev/null) &
        apt_pid=$!
    else
        echo "setup: YADE is missing and this is not root: run 'sudo apt-get install -y yade' for the DEM parts" >&2
    fi
fi
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    "$PY" -m venv .venv
fi
# the kernels need numpy, scipy and numba only: with those in, they compile beside the rest of the install (a first
# run would otherwise wait for them)
kernel_deps=$(.venv/bin/python - 2>/dev/null <<'EOF' || true
import re, tomllib
deps = tomllib.load(open("pyproject.toml", "rb"))["project"]["dependencies"]
print(" ".join(d for d in deps if re.match(r"(numpy|scipy|numba)\b", d)))
EOF
)
compile_pid=""
if [ -n "$kernel_deps" ]; then
    # shellcheck disable=SC2086 # one requirement per word
    .venv/bin/python -m pip install -q --disable-pip-version-check $kernel_deps 2>&1 | grep -v '^WARNING: Location' >&2 || true
    PYTHONPATH="$PWD" .venv/bin/python -m salt_core.cli compile >&2 &
    compile_pid=$!
fi
.venv/bin/python -m pip install -q --disable-pip-version-check -e ".[dev]" 2>&1 | grep -v '^WARNING: Location' >&2 || true
.venv/bin/python -c "import salt_core, numpy, scipy, numba, matplotlib, pytest, hypothesis, tqdm, pyarrow, distributed"
if [ -n "$compile_pid" ]; then
    wait "$compile_pid" || echo "setup: compiling the kernels failed; the first run compiles them" >&2
fi
if [ -n "$apt_pid" ] && ! wait "$apt_pid"; then
    echo "setup: 'apt-get install -y yade' failed; the DEM parts need YADE (see the lines above)" >&2
    exit 1
fi

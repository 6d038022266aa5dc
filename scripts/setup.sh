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
.venv/bin/python -m pip install -q --disable-pip-version-check -e ".[dev]" 2>&1 | grep -v '^WARNING: Location' >&2 || true
.venv/bin/python -c "import salt_core, numpy, scipy, numba, matplotlib, pytest, hypothesis, tqdm, pyarrow, distributed"
if [ -n "$apt_pid" ] && kill -0 "$apt_pid" 2>/dev/null; then
    # YADE is still installing: compile the kernels meanwhile (the first run would wait for them)
    .venv/bin/saltation compile >&2 || true
fi
if [ -n "$apt_pid" ] && ! wait "$apt_pid"; then
    echo "setup: 'apt-get install -y yade' failed; the DEM parts need YADE (see the lines above)" >&2
    exit 1
fi

#!/usr/bin/env bash
# The lower end of pyproject.toml's dependency ranges: a venv (outside the repo) with every
# runtime dependency at its declared floor (the ">=" of pyproject.toml), the test tools at
# whatever fits, neuroedge installed editable, then the test suite. Not run by .ci/run or
# `make test` (it takes a few minutes of downloads and a full suite): `make lowest`.
#
#   benchmarks/lowest_deps.sh [VENV]       (default /tmp/neuroedge-lowest; PYTHON=python3.11)
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${1:-/tmp/neuroedge-lowest}
PYTHON=${PYTHON:-python3.11}
rm -rf "$VENV"
"$PYTHON" -m venv "$VENV"
"$VENV/bin/python" -m pip install --quiet --upgrade pip
# name==floor for every runtime dependency, read from pyproject.toml
"$VENV/bin/python" - > "$VENV/floors.txt" <<'PY'
import re, tomllib
project = tomllib.load(open("pyproject.toml", "rb"))["project"]
extras = project["optional-dependencies"]
# the runtime dependencies, and the optional ones the suite needs (extras zenoh and clarabel,
# python-control from dev) at their floors too
deps = (project["dependencies"] + extras["zenoh"] + extras["clarabel"]
        + [d for d in extras["dev"] if d.startswith("control")])
for d in deps:
    m = re.fullmatch(r"\s*([A-Za-z0-9_.\-]+)(\[[^\]]*\])?\s*(.*)", d)
    floor = re.search(r">=\s*([0-9][^,\s]*)", m.group(3))
    if floor is None:
        raise SystemExit(f"{d}: no lower bound declared")
    print(f"{m.group(1)}=={floor.group(1)}")
PY
echo "floors:"; sed 's/^/  /' "$VENV/floors.txt"
"$VENV/bin/python" -m pip install --quiet -c "$VENV/floors.txt" -e ".[dev]"
"$VENV/bin/python" -m pip check
echo "installed:"
"$VENV/bin/python" -m pip freeze | grep -i -E "^($(cut -d= -f1 "$VENV/floors.txt" | paste -sd'|'))==" \
    | sed 's/^/  /'
# the suite against the installed package (the numba cache of .venv is not shared)
NUMBA_CACHE_DIR="$VENV/numba-cache" "$VENV/bin/python" -m pytest -p no:cacheprovider  # addopts has -q: the closing line counts

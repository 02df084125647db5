# Sourced by scripts/render, scripts/test, scripts/compare: create or reuse .venv in the
# checkout and install vfray (editable, with the test extra) when setup.cfg changed.
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${VFRAY_VENV:-$REPO/.venv}"
PY="${PYTHON:-python3}"
export PIP_DISABLE_PIP_VERSION_CHECK=1
if [ ! -x "$VENV/bin/python" ]; then
    echo "vfray: creating virtual environment $VENV" >&2
    "$PY" -m venv "$VENV"
fi
STAMP="$VENV/.vfray-installed"
WANT="$(cat "$REPO/setup.cfg" "$REPO/pyproject.toml" | sha256sum | cut -d' ' -f1)"
if [ ! -f "$STAMP" ] || [ "$(cat "$STAMP")" != "$WANT" ] || ! "$VENV/bin/python" -c "import vfray" 2>/dev/null; then
    echo "vfray: installing vfray and its dependencies into $VENV" >&2
    "$VENV/bin/python" -m pip install --quiet --upgrade pip >&2
    "$VENV/bin/python" -m pip install --quiet -e "$REPO[test]" >&2
    echo "$WANT" > "$STAMP"
fi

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
    LOG="$VENV/install.log"
    if ! { "$VENV/bin/python" -m pip install --upgrade pip && "$VENV/bin/python" -m pip install -e "$REPO[test]"; } >"$LOG" 2>&1; then
        tail -n 30 "$LOG" >&2
        echo "vfray: installation failed; full log in $LOG" >&2
        exit 1
    fi
    echo "$WANT" > "$STAMP"
fi

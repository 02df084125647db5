# Sourced by scripts/render, scripts/test, scripts/compare: create or reuse .venv in the
# checkout and install vfray (editable, with the test extra) when setup.cfg changed. Then ask whether
# PoCL builds on this CPU (`vfray devices --probe pocl`, cached per CPU); where it cannot, install the
# intel-cpu extra (Intel's OpenCL CPU runtime) and record that in the stamp.
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${VFRAY_VENV:-$REPO/.venv}"
PY="${PYTHON:-python3}"
export PIP_DISABLE_PIP_VERSION_CHECK=1
if [ ! -x "$VENV/bin/python" ]; then
    echo "vfray: creating virtual environment $VENV" >&2
    "$PY" -m venv "$VENV"
fi
# The stamp: the hash of the package's metadata, the extras installed beside `test`, and whether the
# intel-cpu fallback was found not to install here (then it is not tried again until setup.cfg changes).
STAMP="$VENV/.vfray-installed"
WANT="$(cat "$REPO/setup.cfg" "$REPO/pyproject.toml" | sha256sum | cut -d' ' -f1)"
HAVE="$(head -n 1 "$STAMP" 2>/dev/null || true)"
EXTRAS="$(sed -n 's/^extras: //p' "$STAMP" 2>/dev/null || true)"
FALLBACK="$(sed -n 's/^fallback: //p' "$STAMP" 2>/dev/null || true)"
LOG="$VENV/install.log"
vfray_install() {   # vfray_install EXTRAS: pip install -e .[EXTRAS], the log in $LOG, its tail on failure
    if ! { "$VENV/bin/python" -m pip install --upgrade pip && "$VENV/bin/python" -m pip install -e "$REPO[$1]"; } \
            >"$LOG" 2>&1; then
        tail -n 30 "$LOG" >&2
        echo "vfray: installation failed; full log in $LOG" >&2
        return 1
    fi
}
if [ "$HAVE" != "$WANT" ] || ! "$VENV/bin/python" -c "import vfray" 2>/dev/null; then
    echo "vfray: installing vfray and its dependencies into $VENV" >&2
    vfray_install "test${EXTRAS:+,$EXTRAS}" || exit 1
    FALLBACK=""
    printf '%s\nextras: %s\n' "$WANT" "$EXTRAS" > "$STAMP"
fi
case ",$EXTRAS,$FALLBACK" in
    *,intel-cpu,*|*unavailable) ;;
    *)
        rc=0
        why="$("$VENV/bin/python" -m vfray devices --probe pocl 2>&1)" || rc=$?
        if [ "$rc" -ne 0 ]; then
            echo "${why:-vfray: PoCL cannot build here}" | tail -n 1 >&2
            echo "vfray: installing Intel's OpenCL CPU runtime (vfray[intel-cpu]; Intel's licence, about 800 MB)" >&2
            if vfray_install "test,intel-cpu"; then
                EXTRAS="intel-cpu"
                printf '%s\nextras: %s\n' "$WANT" "$EXTRAS" > "$STAMP"
                "$VENV/bin/python" -m vfray devices --probe intel >/dev/null 2>&1 \
                    || echo "vfray: Intel's CPU runtime does not build here either: vfray needs a GPU on this machine" >&2
            else
                printf '%s\nextras: %s\nfallback: unavailable\n' "$WANT" "$EXTRAS" > "$STAMP"
                echo "vfray: Intel's CPU runtime does not install here: vfray needs a GPU on this machine" >&2
            fi
        fi
        ;;
esac

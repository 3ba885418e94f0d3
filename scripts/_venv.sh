# Sourced by scripts/run and scripts/test: make the virtual environment $ONEARM_VENV
# (default .venv) once and install onearm with the extras in $ONEARM_EXTRAS; reinstall
# only when pyproject.toml or the extras change (a stamp file in the environment says
# what is installed). Sets VENV.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${ONEARM_VENV:-$ROOT/.venv}"
PY="${PYTHON:-python3}"
if [ ! -x "$VENV/bin/python" ]; then
    echo "onearm: creating the virtual environment $VENV" >&2
    "$PY" -m venv "$VENV"
fi
stamp="$VENV/.onearm-$(echo "$ONEARM_EXTRAS" | tr ',' '-')-$(cksum < "$ROOT/pyproject.toml" | cut -d' ' -f1)"
if [ ! -e "$stamp" ]; then
    echo "onearm: installing onearm[$ONEARM_EXTRAS] into $VENV (once)" >&2
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -e "$ROOT[$ONEARM_EXTRAS]"
    rm -f "$VENV"/.onearm-*
    touch "$stamp"
fi

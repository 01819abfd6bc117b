#!/usr/bin/env bash
# Sets up the virtual environment (outside the clone, rebuilt when pyproject.toml
# changes) and runs the project's two jobs:
#   ./dev.sh repro [--profile NAME]   the DVC pipeline (default profile: params.yaml)
#   ./dev.sh test                     the test suite, the whole pipeline on the ci profile (in a scratch copy), then its gate
#   ./dev.sh pull                     the default run's trained models from remote/ (seepp pull)
#   ./dev.sh seepp ARGS               one seepp command inside the environment
#   ./dev.sh shell                    a shell inside the environment
set -euo pipefail
cd "$(dirname "$0")"

VENV="${SEEPP_VENV:-$HOME/.cache/seepp/venv}"
PYTHON="${SEEPP_PYTHON:-python3}"
export HF_HUB_OFFLINE=1 MLFLOW_DISABLE_TELEMETRY=true DO_NOT_TRACK=true DVC_NO_ANALYTICS=1

stamp="$(sha256sum pyproject.toml | cut -d' ' -f1)"
if [ "$(cat "$VENV/.pyproject.sha256" 2>/dev/null)" != "$stamp" ]; then
    echo "dev.sh: building $VENV (pyproject.toml changed or venv missing)" >&2
    rm -rf "$VENV"
    "$PYTHON" -m venv "$VENV"
    # grep: this machine's pip config names find-links folders that may not exist
    "$VENV/bin/pip" install --quiet --upgrade pip 'setuptools>=77' 2>&1 | grep -v '^WARNING: Location' >&2 || true
    "$VENV/bin/pip" install --quiet -e '.[dev]' 2>&1 | grep -v '^WARNING: Location' >&2 || true
    "$VENV/bin/python" -c 'import seepp, pybullet, dvc, torchvision, open_clip, sentence_transformers, skimage, lpips, pycvvdp, playwright' 2>/dev/null || { echo "dev.sh: install failed" >&2; exit 1; }
    echo "$stamp" > "$VENV/.pyproject.sha256"
fi
# The venv outlives clones: point its editable install at this one (no dependency work). Asked
# from /, since from here this clone's own seepp/ folder would answer for the installed one.
if [ "$(cd / && "$VENV/bin/python" -c 'import seepp, os; print(os.path.dirname(os.path.dirname(seepp.__file__)))' 2>/dev/null)" != "$PWD" ]; then
    "$VENV/bin/pip" install --quiet --no-deps --no-build-isolation -e . 2>&1 | grep -v '^WARNING: Location' >&2 || true
fi
export PATH="$VENV/bin:$PATH"

case "${1:-}" in
    repro) shift; seepp repro "$@" ;;
    test) shift
        # The browser test drives Debian's chromium (Playwright cannot download its own here).
        if [ ! -x /usr/bin/chromium ]; then
            echo "dev.sh: installing Debian's chromium for tests/test_plots_page.py" >&2
            { apt-get update -qq && apt-get install -y -qq --no-install-recommends chromium; } >/dev/null 2>&1 \
                || echo "dev.sh: could not install chromium (apt-get, as root); the browser test will fail" >&2
        fi
        pytest -q "$@"
        # The ci pipeline runs in a scratch workspace (a copy of the working tree, no data, no cache), so
        # the committed results, dvc.lock and params.yaml stay as they are.
        scratch="$(mktemp -d "${TMPDIR:-/tmp}/seepp-ci.XXXXXX")"
        seepp repro --profile ci --workspace "$scratch" \
            || { echo "dev.sh: the ci run failed; it is in $scratch" >&2; exit 1; }
        seepp check --run "$scratch" || { echo "dev.sh: the ci run is kept in $scratch" \
            "(\`seepp check --update --run $scratch\` writes the baseline from it)" >&2; exit 1; }
        rm -rf "$scratch" ;;
    pull) seepp pull ;;
    seepp) shift; exec seepp "$@" ;;
    shell) exec "${SHELL:-bash}" ;;
    *) echo "usage: ./dev.sh repro [--profile NAME] | test [PYTEST ARGS] | pull | seepp ARGS | shell" >&2; exit 2 ;;
esac

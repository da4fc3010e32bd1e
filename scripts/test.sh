#!/usr/bin/env bash
# The test command (README, .ci/run): makes the Python oracle venv once, then runs the
# whole Rust test suite with it.
#
# The venv (rosbags, mcap, mcap-ros2-support, evo, cyclonedds; versions pinned below) lives in
# $SEXTANT_VENV, by default $CARGO_TARGET_DIR/venvs/oracles (target/venvs/oracles without
# CARGO_TARGET_DIR), and is rebuilt only when the pins change. Its python is exported as
# SEXTANT_PYTHON: the oracle tests fail without it, saying to run this script.
# Extra arguments go to `cargo test` (e.g. scripts/test.sh -p sextant-io).
set -euo pipefail
cd "$(dirname "$0")/.."

PINS="rosbags==0.11.9 mcap==1.6.0 mcap-ros2-support==0.6.0 evo==1.38.1 cyclonedds==11.0.1"
VENV="${SEXTANT_VENV:-${CARGO_TARGET_DIR:-$PWD/target}/venvs/oracles}"
if [ ! -x "$VENV/bin/python" ] || [ "$(cat "$VENV/.sextant-pins" 2>/dev/null)" != "$PINS" ]; then
    echo "== making the Python oracle venv in $VENV ($PINS)"
    rm -rf "$VENV"
    python3 -m venv "$VENV"
    # shellcheck disable=SC2086
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check $PINS
    echo "$PINS" > "$VENV/.sextant-pins"
fi
export SEXTANT_PYTHON="$VENV/bin/python"
exec cargo test --workspace "$@"

#!/usr/bin/env bash
# The test command of the README: every unit, integration, validation and CLI test, in the
# release profile that the binaries use too.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/sonopeen-target}"
exec cargo test --release --workspace --locked "$@" -- --test-threads 2

#!/usr/bin/env bash
# The whole check, as CI runs it: formatting, lints, then every test (unit, end-to-end and the
# paper's scenarios) in release mode. The end-to-end tests build the binaries they need; the
# flight-log tests also need a Python with tests/python/requirements.txt, made here.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

# The Python side of tests/flightlog.rs (an independent reader of flight.mcap, a Foxglove
# WebSocket client): a venv in target/pyenv holding tests/python/requirements.txt, made when
# missing and made again when the requirements change (the stamp is the file installed).
pyenv="$root/target/pyenv"
requirements="$root/tests/python/requirements.txt"
stamp="$pyenv/requirements.installed"
if ! [ -x "$pyenv/bin/python" ] || ! cmp -s "$requirements" "$stamp"; then
  echo "== python venv target/pyenv (tests/python/requirements.txt)"
  rm -rf "$pyenv"
  if ! python3 -m venv "$pyenv" >/dev/null 2>&1; then
    # Debian's python3 without ensurepip: its python3-venv package brings it.
    rm -rf "$pyenv"
    if ! command -v apt-get >/dev/null; then
      echo "python3 -m venv failed and there is no apt-get to install python3-venv" >&2
      exit 1
    fi
    apt-get install -y -qq python3-venv >/dev/null 2>&1 ||
      { apt-get update -qq >/dev/null && apt-get install -y -qq python3-venv >/dev/null; }
    python3 -m venv "$pyenv"
  fi
  "$pyenv/bin/pip" install -q --disable-pip-version-check -r "$requirements"
  cp "$requirements" "$stamp"
fi
export OCTO_PYTHON="$pyenv/bin/python"

echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy"
cargo clippy --workspace --all-targets --quiet -- -D warnings
echo "== cargo test"
cargo test --workspace --release

#!/usr/bin/env bash
# The Python package's CI: a fresh virtual environment, `pip install ./python` (maturin comes
# from the package index; the extension builds from source with the Rust toolchain), then the
# pytest suite, checked against the `rcal` command built from the same checkout.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
python=${PYTHON:-python3}
command -v "$python" >/dev/null || { echo "$python is required (CPython 3.9 or later)"; exit 1; }

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$python" -m venv "$work/venv"
pip="$work/venv/bin/pip"
"$pip" install --quiet --upgrade pip
# Share the checkout's compiled dependencies with the extension's build.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target}"
"$pip" install --quiet ./python numpy scipy scikit-learn pytest

(cd python && cargo fmt --check)
cargo build --release --bin rcal
export RCAL_BIN="$CARGO_TARGET_DIR/release/rcal"
# Run outside the checkout, so that `import rcal` is the installed package (from python/, the
# source folder python/rcal would shadow it, with whatever extension a `maturin develop` left there).
cd "$work"
"$work/venv/bin/python" -c "import rcal; print('rcal', rcal.__version__, 'from', rcal.__file__, 'Highway mean V*', rcal.Highway().solve()[0].mean())"
"$work/venv/bin/python" -m pytest -q -p no:cacheprovider "$root/python/tests"

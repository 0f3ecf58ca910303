#!/usr/bin/env bash
# `pip install ./python` with nothing but Debian's packages and no package index: into a fresh
# venv that sees the system's site-packages (python3-grpcio, python3-numpy, python3-protobuf),
# then the package's pytest suite against the installed copy. Usage: pip_install_test.sh SOURCE_DIR
set -euo pipefail
source_dir="$1"
venv=$(mktemp -d)
trap 'rm -rf "$venv"' EXIT
/usr/bin/python3 -m venv --system-site-packages "$venv"
"$venv/bin/pip" install --no-input --no-index --quiet "$source_dir/python"
cd "$venv"
RAPIDPLAN_TEST_INSTALLED=1 "$venv/bin/python" -c 'import rapidplan, sys; assert rapidplan.__file__.startswith(sys.prefix), rapidplan.__file__'
RAPIDPLAN_TEST_INSTALLED=1 "$venv/bin/python" -m pytest -q -p no:cacheprovider "$source_dir/python/tests"

#!/usr/bin/env bash
# Idempotent fresh-machine setup: system libraries (apt-get, as root), a Python venv with the
# tools the tests and plots need. Rust crates are fetched by cargo itself.
#
# HDF5 decision: Debian's libhdf5-dev (1.10) through pkg-config, not hdf5-metno's `static`
# feature, which needs cmake >= 3.26 (Debian bookworm ships 3.25) and adds a long C build to
# every fresh CI machine.
set -euo pipefail
cd "$(dirname "$0")/.."

need_pkgs=()
for p in libhdf5-dev pkg-config; do
  dpkg -s "$p" >/dev/null 2>&1 || need_pkgs+=("$p")
done
if [ ${#need_pkgs[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ]; then
    echo "setup: apt-get install ${need_pkgs[*]}" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends "${need_pkgs[@]}" >/dev/null
  else
    echo "setup: missing system packages ${need_pkgs[*]}; run as root or install them" >&2
    exit 1
  fi
fi

if [ "${POREFRAC_SKIP_VENV:-0}" != 1 ]; then
  if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
  fi
  stamp=.venv/.porefrac-reqs
  reqs="maturin>=1.5,<2 pytest>=7 numpy>=1.21 matplotlib>=3.5"
  if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$reqs" ]; then
    # shellcheck disable=SC2086
    .venv/bin/pip install -q --disable-pip-version-check $reqs
    echo "$reqs" > "$stamp"
  fi
fi

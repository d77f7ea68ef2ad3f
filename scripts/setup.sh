#!/usr/bin/env bash
# Install what a fresh Debian 12 machine lacks to build and test spoutlab:
# the HDF5 C library (hdf5-metno links it dynamically), pkg-config and a C
# toolchain, and Chromium (headless, for the summary page test). Rust
# itself comes from rustup (stable >= 1.89).
# Optional peers (not needed for build or tests): LIGGGHTS (`--peers`).
set -euo pipefail
need=()
dpkg -s libhdf5-dev >/dev/null 2>&1 || need+=(libhdf5-dev)
dpkg -s pkg-config >/dev/null 2>&1 || need+=(pkg-config)
command -v cc >/dev/null 2>&1 || need+=(build-essential)
# The Python tests (.ci/run) make a virtual environment.
python3 -c "import venv, ensurepip" >/dev/null 2>&1 || need+=(python3-venv python3-pip)
# The summary page test renders report.html in a headless browser.
command -v chromium >/dev/null 2>&1 || need+=(chromium)
if [[ "${1:-}" == "--peers" ]]; then
    command -v liggghts >/dev/null 2>&1 || need+=(liggghts)
fi
if [[ ${#need[@]} -gt 0 ]]; then
    SUDO=""
    [[ $(id -u) -ne 0 ]] && SUDO="sudo"
    echo "setup.sh: installing ${need[*]}"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need[@]}"
fi
command -v cargo >/dev/null 2>&1 || { echo "setup.sh: cargo not found; install Rust stable with rustup" >&2; exit 1; }
echo "setup.sh: ready"

#!/usr/bin/env bash
# Installs the Debian 12 packages pcl_fuser needs to build, test and train (run as root).
set -euo pipefail
export DEBIAN_FRONTEND=noninteractive
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
PKGS="build-essential cmake libpcl-dev libeigen3-dev nlohmann-json3-dev libgtest-dev
  python3 python3-dev python3-numpy python3-pybind11 pybind11-dev python3-pytest python3-torch libopenblas0-pthread"
missing=""
for p in $PKGS; do dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"; done
if [ -n "$missing" ]; then
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends $missing
fi

#!/usr/bin/env bash
# Installs the Debian 12 packages scrubplan needs to build, test and run (as root, or via sudo).
# Skips apt entirely when everything is already installed.
set -euo pipefail
PACKAGES=(
  build-essential cmake g++ pkg-config
  libeigen3-dev            # the core
  catch2                   # tests (Catch2 v2.13)
  libbenchmark-dev         # bench/
  libcli11-dev             # apps: argument parsing
  nlohmann-json3-dev       # io: JSON
  liblzf-dev               # io: PCD binary_compressed
  libpng-dev libtiff-dev   # io: 16-bit depth images
  libtinyobjloader-dev     # io: OBJ meshes
  libtinyxml2-dev          # io: Kinect intrinsics XML, URDF
  libopenni2-dev           # scrubplan-run --camera openni2 (PrimeSense / Orbbec Astra, .oni)
  libreaderwriterqueue-dev # bench/: the SPSC queue peer (header-only)
  python3 python3-scipy python3-numpy   # the SciPy reference test
  clang-format             # the formatting gate
  pmccabe                  # the function-length gate (tests/check_structure.py)
  clang-14 libclang-rt-14-dev   # fuzz/: libFuzzer targets (scripts/fuzz.sh, the fuzz preset)
)
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "scrubplan: installing ${missing[*]}"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"

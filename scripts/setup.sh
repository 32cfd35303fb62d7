#!/usr/bin/env bash
# Installs what the build and the reports need beyond the Rust toolchain: libclang, for the
# bindgen step of iceoryx2's POSIX layer, and a TrueType font (DejaVu) for the text of
# `vantage report`'s plots; and for the tests, Python packages no one here wrote: `rosbags`
# writes the ROS 2 bag that `vantage run --source` is tested on (tests/tests/source.rs),
# `websockets` and `mcap-ros2-support` make the Foxglove client of the live view's test
# (tests/tests/live.rs) and read the log in CI, `cyclonedds` (Eclipse Cyclone DDS, its C library
# in the wheel) is the ROS 2 subscriber of tests/tests/ros2.rs. Safe to run again; installs only
# what is missing.
set -euo pipefail
missing=()
if ! ls /usr/lib/llvm-*/lib/libclang.so >/dev/null 2>&1 && ! ls /usr/lib/*/libclang*.so* >/dev/null 2>&1; then
  missing+=(libclang-dev)
fi
if [ -z "${VANTAGE_FONT:-}" ] && [ ! -e /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ]; then
  missing+=(fonts-dejavu-core)
fi
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi
if ! python3 -c "import rosbags.rosbag2, numpy, websockets, mcap_ros2, cyclonedds.domain" >/dev/null 2>&1; then
  python3 -m pip install -q rosbags websockets mcap-ros2-support cyclonedds
fi

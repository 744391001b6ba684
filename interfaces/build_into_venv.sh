#!/usr/bin/env bash
# Build aerial_cap_interfaces with colcon and install it into the venv's own prefix (`make install` runs this).
#
# The venv is an ament prefix already (the ROS wheels put their CMake configs under <venv>/share and their
# libraries under <venv>/lib). A merged install into it puts the generated Python package into the venv's
# site-packages (on sys.path) and the type support libraries into <venv>/lib, which the wheels' start-up hook
# (ros_wheels_bootstrapper) puts on LD_LIBRARY_PATH of every Python process of the venv: the types import
# without sourcing anything. Build and log files go to <venv>/colcon/.
#
# usage: interfaces/build_into_venv.sh VENV
set -euo pipefail
VENV="$(cd "${1:?usage: $0 VENV}" && pwd)"
HERE="$(cd "$(dirname "$0")" && pwd)"
PY="$VENV/bin/python"

# ---------------------------------------------------------------- prerequisites, all checked before building
missing=()
if command -v cmake >/dev/null 2>&1; then
  version="$(cmake --version | sed -n 's/^cmake version \([0-9][0-9.]*\).*/\1/p')"
  if ! printf '%s\n%s\n' 3.21 "$version" | sort -V -C; then
    missing+=("CMake >= 3.21 (found cmake $version at $(command -v cmake))")
  fi
else
  missing+=("CMake >= 3.21 (no cmake on PATH)")
fi
cc_found=""
for c in "${CC:+${CC%% *}}" cc gcc clang; do [ -n "$c" ] && command -v "$c" >/dev/null 2>&1 && { cc_found="$c"; break; }; done
[ -n "$cc_found" ] || missing+=("a C compiler (cc, gcc or clang on PATH, or CC)")
cxx_found=""
for c in "${CXX:+${CXX%% *}}" c++ g++ clang++; do [ -n "$c" ] && command -v "$c" >/dev/null 2>&1 && { cxx_found="$c"; break; }; done
[ -n "$cxx_found" ] || missing+=("a C++ compiler (c++, g++ or clang++ on PATH, or CXX)")
include="$("$PY" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
[ -f "$include/Python.h" ] || missing+=("the Python $("$PY" -c 'import sys; print("%d.%d" % sys.version_info[:2])') \
headers (no Python.h in $include: install the interpreter's development package, e.g. python3-dev)")
"$PY" -c 'import colcon_core' 2>/dev/null || missing+=("colcon in the venv (pip install -r requirements.txt -c constraints.txt)")
if [ ${#missing[@]} -gt 0 ]; then
  echo "cannot build aerial_cap_interfaces: missing" >&2
  for m in "${missing[@]}"; do echo "  - $m" >&2; done
  exit 1
fi

# ---------------------------------------------------------------- the build
echo "building aerial_cap_interfaces into $VENV (colcon, about a minute on 2 cores)"
began=$(date +%s)
log="$VENV/colcon/build.log"
mkdir -p "$VENV/colcon"
if ! env -u AMENT_PREFIX_PATH -u COLCON_PREFIX_PATH -u CMAKE_PREFIX_PATH \
    PATH="$VENV/bin:$PATH" CMAKE_PREFIX_PATH="$VENV" AMENT_PREFIX_PATH="$VENV" \
    "$VENV/bin/colcon" --log-base "$VENV/colcon/log" build --base-paths "$HERE" \
    --build-base "$VENV/colcon/build" --install-base "$VENV" --merge-install \
    --cmake-args -DBUILD_TESTING=OFF >"$log" 2>&1; then
  tail -40 "$log" >&2
  echo "colcon build of aerial_cap_interfaces failed (full output: $log)" >&2
  exit 1
fi
cd /
"$PY" -c "from aerial_cap_interfaces.srv import PlanTaskTrajectory; from aerial_cap_interfaces.action import ExecuteTaskTrajectory, PlanAndExecute" \
  || { echo "aerial_cap_interfaces was built but does not import from $PY" >&2; exit 1; }
echo "aerial_cap_interfaces built in $(( $(date +%s) - began )) s"

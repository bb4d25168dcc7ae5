#!/usr/bin/env bash
# The core needs only Eigen (docs/embedded.md), checked three ways:
#  1. no source or header of the core includes a desktop header (fmt, nlohmann-json, CLI11,
#     iostreams, threads);
#  2. a project that add_subdirectory()s magcal with MAGCAL_BUILD_IO=OFF and MAGCAL_BUILD_CLI=OFF
#     configures with find_package of the desktop and test dependencies disabled, builds against
#     magcal::core and runs a program that checks a fit and a field numerically (main.cpp);
#  3. the same program builds without CMake from every .cpp in src/core/, as a firmware build
#     would (exceptions and RTTI off), and runs.
#
#   run.sh MAGCAL_SOURCE_DIR WORK_DIR CXX_COMPILER WERROR [COMPILER_LAUNCHER]
#
# WORK_DIR is emptied first and kept afterwards (for a look after a failure; under the build tree,
# so that ccache finds the same relative paths on every run).
set -euo pipefail
src=$(cd "$1" && pwd)
work=$2
cxx=$3
werror=$4
launcher=${5:-}
here=$(cd "$(dirname "$0")" && pwd)
rm -rf "$work"
mkdir -p "$work"

# 1. Desktop headers in the core. The pattern is first shown to find them in magcal::io.
desktop='^[[:space:]]*#[[:space:]]*include[[:space:]]*[<"](fmt/|nlohmann/|CLI/|(iostream|fstream|thread)[>"])'
if ! grep -rqE "$desktop" "$src/src/io"; then
  echo "consumer_subdir: the desktop-header pattern finds nothing in src/io: the check is broken"
  exit 1
fi
if grep -rnE "$desktop" "$src/src/core" "$src/include/magcal/core"; then
  echo "consumer_subdir: the core includes the desktop headers above; it must need only Eigen"
  exit 1
fi
echo "consumer_subdir: no desktop header in src/core/ or include/magcal/core/"

# 2. add_subdirectory, core only.
launcher_arg=()
if [ -n "$launcher" ]; then launcher_arg=(-DCMAKE_CXX_COMPILER_LAUNCHER="$launcher"); fi
# (--no-warn-unused-cli: that nothing looked at the CMAKE_DISABLE_FIND_PACKAGE_ variables is
# the point.)
cmake --no-warn-unused-cli -S "$here" -B "$work/build" -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER="$cxx" \
  "${launcher_arg[@]}" -DMAGCAL_SOURCE_DIR="$src" -DMAGCAL_WERROR="$werror" \
  -DCMAKE_DISABLE_FIND_PACKAGE_fmt=ON -DCMAKE_DISABLE_FIND_PACKAGE_nlohmann_json=ON \
  -DCMAKE_DISABLE_FIND_PACKAGE_CLI11=ON -DCMAKE_DISABLE_FIND_PACKAGE_GTest=ON \
  -DCMAKE_DISABLE_FIND_PACKAGE_benchmark=ON > "$work/configure.log" 2>&1 ||
  { cat "$work/configure.log"; echo "consumer_subdir: configure failed"; exit 1; }
cmake --build "$work/build" -j2 > "$work/build.log" 2>&1 ||
  { cat "$work/build.log"; echo "consumer_subdir: build failed"; exit 1; }
"$work/build/consumer_core"

# 3. Without CMake: the compiler, include/, Eigen, every .cpp in src/core/.
eigen=()
while IFS= read -r dir; do
  if [ -n "$dir" ]; then eigen+=(-I"$dir"); fi
done < "$work/build/eigen_include_dirs.txt"
flags=(-std=c++20 -O2 -DNDEBUG -fno-exceptions -fno-rtti -I"$src/include" "${eigen[@]}")
objects=()
mkdir -p "$work/bare"
compile() {  # source object
  $launcher "$cxx" "${flags[@]}" -c "$1" -o "$2" > "$2.log" 2>&1 ||
    { cat "$2.log"; echo "consumer_subdir: compiling $1 without CMake failed"; return 1; }
}
pids=()
for file in "$src"/src/core/*.cpp "$here/main.cpp"; do
  object="$work/bare/$(basename "$file" .cpp).o"
  objects+=("$object")
  compile "$file" "$object" &
  pids+=($!)
  # Two at a time.
  if ((${#pids[@]} >= 2)); then wait "${pids[0]}"; pids=("${pids[@]:1}"); fi
done
for pid in "${pids[@]}"; do wait "$pid"; done
"$cxx" "${objects[@]}" -o "$work/bare/consumer_core" ||
  { echo "consumer_subdir: linking the build without CMake failed"; exit 1; }
echo "consumer_subdir: built from ${#objects[@]} files without CMake"
"$work/bare/consumer_core"

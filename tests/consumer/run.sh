#!/usr/bin/env bash
# Installs the magcal build tree into a temporary prefix and builds and runs a find_package consumer
# of the components core and io (and cli, the executable, when CLI is ON); then checks that asking
# for a component the installation lacks fails the consumer's configure.
#
#   run.sh BUILD_DIR [CLI]
set -euo pipefail
build_dir=$1
cli=${2:-OFF}
source_dir=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cmake --install "$build_dir" --prefix "$work/prefix" > "$work/install.log"
cmake -S "$source_dir" -B "$work/build" -DCMAKE_PREFIX_PATH="$work/prefix" \
  -DCMAKE_BUILD_TYPE=Release -DMAGCAL_CONSUMER_CLI="$cli" > "$work/configure.log" ||
  { cat "$work/configure.log"; exit 1; }
cmake --build "$work/build" > "$work/build.log" || { cat "$work/build.log"; exit 1; }
"$work/build/consumer"

if cmake -S "$source_dir" -B "$work/missing" -DCMAKE_PREFIX_PATH="$work/prefix" \
     -DMAGCAL_CONSUMER_EXTRA_COMPONENT=no_such_component > "$work/missing.log" 2>&1; then
  cat "$work/missing.log"
  echo "consumer: find_package(magcal COMPONENTS no_such_component) did not fail"
  exit 1
fi
# (CMake rewraps the message: lines joined, spaces squeezed.)
if ! tr -s ' \n' '  ' < "$work/missing.log" | grep -q "component 'no_such_component' was not built"; then
  cat "$work/missing.log"
  echo "consumer: the failure does not name the missing component"
  exit 1
fi
echo "consumer: a missing component fails find_package, naming it"

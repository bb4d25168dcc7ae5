#!/usr/bin/env bash
# Set up, build, and calibrate the bundled QMC5883L recording (data/qmc5883l-tumble).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh -DMAGCAL_BUILD_TESTS=OFF -DMAGCAL_BUILD_BENCH=OFF
input=data/qmc5883l-tumble/filtered_raw_data.csv
echo
echo "== magcal fit $input   (default: ml, model chosen by BIC)"
./build/magcal fit "$input" --output build/qmc5883l-cal.json
echo
echo "== magcal fit $input --compare   (every method on the same file)"
./build/magcal fit "$input" --compare --quiet

#!/usr/bin/env bash
# Regenerates src/core/geomag_coefficients.cpp from the coefficient files in data/geomag/ (after
# replacing or editing one of them; docs/geomag.md). Commit the result: the test
# geomag_coefficients_up_to_date fails while the committed file differs from what the data gives.
set -euo pipefail
cd "$(dirname "$0")/.."
cmake -P cmake/embed_geomag.cmake

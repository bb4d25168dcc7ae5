#!/usr/bin/env bash
# Checks that every git-tracked C++ file (*.cpp, *.hpp, *.h) is formatted as the project's
# .clang-format says, with clang-format 14 (CLANG_FORMAT=/path/to/clang-format to choose another
# binary). Changes nothing; exits 1 naming the files that differ, and how to fix them.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ -n "${CLANG_FORMAT:-}" ]; then
  tool="$CLANG_FORMAT"
elif command -v clang-format-14 > /dev/null; then
  tool=clang-format-14
else
  tool=clang-format
fi
if ! command -v "$tool" > /dev/null; then
  echo "check_format: $tool not found; install clang-format 14 (Debian: apt-get install" \
    "clang-format-14) or set CLANG_FORMAT to its path" >&2
  exit 1
fi
version=$("$tool" --version)
if [[ ! "$version" =~ version\ 14\. ]]; then
  echo "check_format: warning: $tool is not clang-format 14 ($version); its layout may differ" \
    "from the one CI checks" >&2
fi

files=()
while IFS= read -r -d '' f; do
  if [ -f "$f" ]; then files+=("$f"); fi  # tracked but deleted in the work tree: nothing to check
done < <(git ls-files -z -- '*.cpp' '*.hpp' '*.h' ':!src/core/geomag_coefficients.cpp')
# Left out: src/core/geomag_coefficients.cpp, written by cmake/embed_geomag.cmake (the test
# geomag_coefficients_up_to_date holds it byte for byte to the generator's output).

# One clang-format run over all of them; it names each file that differs in its messages
# ("FILE:LINE:COL: error: code should be clang-formatted").
bad=()
if ((${#files[@]})) && ! out=$("$tool" --style=file --dry-run --Werror "${files[@]}" 2>&1); then
  while IFS= read -r f; do bad+=("$f"); done < <(
    printf '%s\n' "$out" | sed -n 's/^\(.*\):[0-9]*:[0-9]*: error: .*/\1/p' | sort -u)
  if ((${#bad[@]} == 0)); then  # it failed without naming a file: say why
    printf '%s\n' "$out" >&2
    echo "check_format: $tool failed" >&2
    exit 1
  fi
fi

if ((${#bad[@]})); then
  echo "check_format: ${#bad[@]} of ${#files[@]} files are not formatted as .clang-format says:" >&2
  printf '  %s\n' "${bad[@]}" >&2
  echo "Fix each with: clang-format -i FILE (here: $tool -i ${bad[*]})" >&2
  exit 1
fi
echo "check_format: ${#files[@]} files formatted as .clang-format says"

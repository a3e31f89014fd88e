#!/usr/bin/env bash
# Fails, naming the files, when a tracked C or C++ file differs from what .clang-format makes of it,
# when a Python file differs from black's format (pyproject.toml), or when pyflakes finds an unused
# import, an undefined name or the like. Fix with:
#   git ls-files '*.c' '*.cpp' '*.h' '*.inc' | xargs clang-format -i
#   black $(git ls-files '*.py')
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$root"
status=0
mapfile -t cxx < <(git ls-files '*.c' '*.cpp' '*.h' '*.inc')
mapfile -t python < <(git ls-files '*.py')
report="$(mktemp)"
trap 'rm -f "$report"' EXIT
if ! clang-format --dry-run --Werror "${cxx[@]}" 2> "$report"; then
  echo "check-format: not formatted with .clang-format:"
  grep -o '^[^:]*:[0-9]*:[0-9]*: error' "$report" | cut -d: -f1 | sort -u | sed 's/^/  /'
  status=1
fi
if ! black --check "${python[@]}" 2> "$report"; then
  echo "check-format: not formatted with black:"
  grep '^would reformat' "$report" | sed 's/^would reformat /  /'
  status=1
fi
if ! /usr/bin/python3 -m pyflakes "${python[@]}"; then
  echo "check-format: pyflakes found the problems above"
  status=1
fi
if [ "$status" = 0 ]; then
  echo "check-format: ${#cxx[@]} C/C++ and ${#python[@]} Python files formatted, pyflakes clean"
fi
exit "$status"

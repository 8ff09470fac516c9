#!/usr/bin/env bash
# crossid ulog --csv against pyulog 1.2.3's ulog2csv on every ULog in ../shared: the same files,
# byte for byte. Skips (exit 77) when ../shared or python3 with numpy is absent.
set -euo pipefail
CROSSID=${CROSSID:?set CROSSID to the crossid program}
here=$(cd "$(dirname "$0")/../.." && pwd)
shared="${CROSSID_SHARED_DIR:-$here/../shared}"
pyulog="$shared/tools/pyulog-1.2.3"
PY=""
for p in /usr/bin/python3 python3; do
  if command -v "$p" >/dev/null && "$p" -c "import numpy" 2>/dev/null; then PY=$p; break; fi
done
if [ ! -d "$pyulog" ] || [ -z "$PY" ]; then
  echo "skipped: needs ../shared/tools/pyulog-1.2.3 and python3 with numpy (apt-get install python3-numpy)"
  exit 77
fi
mapfile -t logs < <(find "$shared/data" -iname '*.ulg' | sort)
[ ${#logs[@]} -gt 0 ] || { echo "skipped: no ULog in ../shared/data"; exit 77; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
files=0
for log in "${logs[@]}"; do
  rm -rf "$work/py" "$work/cx"
  mkdir -p "$work/py" "$work/cx"
  PYTHONPATH="$pyulog" "$PY" -c "import sys; from pyulog.ulog2csv import convert_ulog2csv; convert_ulog2csv(sys.argv[1], None, sys.argv[2], ',', 0, 0)" "$log" "$work/py" >/dev/null
  "$CROSSID" ulog "$log" --csv "$work/cx" --quiet
  if ! diff -r -q "$work/py" "$work/cx"; then
    for f in "$work"/py/*.csv; do
      cmp -s "$f" "$work/cx/$(basename "$f")" || { echo "first difference in $(basename "$f"):"; diff "$f" "$work/cx/$(basename "$f")" | head -5; break; }
    done
    echo "FAILED: $log"
    exit 1
  fi
  n=$(ls "$work/py" | wc -l)
  files=$((files + n))
  echo "$log: $n CSV files equal pyulog's"
done
echo "all ${#logs[@]} ULogs: $files files equal"

#!/usr/bin/env bash
# Certifies a benchmark's results files into leaderboard entries (replaying their episodes) and validates them.
# Usage: bash scripts/certify_results.sh OUT ENV [PRESET [METHOD...]] (default: default, slap pure_planning):
# OUT/ENV/METHOD/PRESET/results[_<split>][.N].json -> leaderboards/ENV/METHOD-PRESET-<split>.json, taking for
# each split the latest rerun (highest .N); results_custom*.json (runs on --task-seeds) are left out.
# An entry that already exists is never overwritten (git rm it first to replace it).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
out="$1"; env="$2"; preset="${3:-default}"
shift $(( $# < 3 ? $# : 3 ))
methods=("$@"); [ ${#methods[@]} -eq 0 ] && methods=(slap pure_planning)
py=.venv/bin/python
mkdir -p "leaderboards/$env"
for method in "${methods[@]}"; do
  dir="$out/$env/$method/$preset"
  declare -A latest=()
  for file in "$dir"/results*.json; do
    name="$(basename "$file" .json)"             # results, results_<split>, results.N or results_<split>.N
    suffix="${name##*.}"                          # a rerun's rank is a number (split names may hold dots)
    if [ "$suffix" != "$name" ] && [[ "$suffix" =~ ^[0-9]+$ ]]; then base="${name%.*}"; rank="$suffix"
    else base="$name"; rank=0; fi
    split="${base#results_}"; [ "$base" = results ] && split=test
    [ "$split" = custom ] && continue              # --task-seeds runs are not on a frozen split
    prev="${latest[$split]:-}"
    if [ -z "$prev" ] || [ "$rank" -gt "${prev%%:*}" ]; then latest[$split]="$rank:$file"; fi
  done
  for split in "${!latest[@]}"; do
    file="${latest[$split]#*:}"
    dest="leaderboards/$env/${method}-${preset}-${split}.json"
    [ -e "$dest" ] && { echo "refusing to overwrite $dest" >&2; exit 2; }
    $py -m slap_bench.leaderboard certify "$file" --sample 0 -o "$dest"
  done
  unset latest
done
$py -m slap_bench.leaderboard validate "leaderboards/$env"/*.json
$py -m slap_bench.leaderboard render

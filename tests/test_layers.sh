#!/usr/bin/env bash
# The layers are enforced: every project include of a source file in a folder names a
# folder that this folder may depend on (the same table as the libraries in the
# folders' CMakeLists.txt). A folder's own headers are included by bare name; "../"
# includes are refused (they would hide a dependency).
#   usage: test_layers.sh SOURCE_DIR
set -euo pipefail
src=${1:?usage: test_layers.sh SOURCE_DIR}
declare -A allowed=(
  [state]=""
  [kernels]="state"
  [engine]="kernels state"
  [measures]="engine kernels state"
  [checkpoint]="measures engine kernels state"
  [protocols]="checkpoint measures engine kernels state"
  [analysis]="checkpoint measures engine kernels state"
  [app]="protocols analysis checkpoint measures engine kernels state"
  [python]="app protocols analysis checkpoint measures engine kernels state"
)
bad=0
for dir in "${!allowed[@]}"; do
  [[ -d $src/$dir ]] || { echo "layer folder $dir/ is missing"; bad=1; continue; }
  while IFS= read -r hit; do
    file=${hit%%:*}; rest=${hit#*:}; line=${rest%%:*}; inc=${rest#*:}
    [[ $inc =~ \"([^\"]*)\" ]] && target=${BASH_REMATCH[1]}
    if [[ $target == ../* ]]; then
      echo "$file:$line: relative include \"$target\" (name the folder instead)"; bad=1; continue
    fi
    [[ $target == */* ]] || continue           # same folder
    folder=${target%%/*}
    [[ $folder == "$dir" ]] && continue
    if [[ " ${allowed[$dir]} " != *" $folder "* ]]; then
      echo "$file:$line: $dir/ may not include $target ($dir/ may use: ${allowed[$dir]:-nothing of ours})"; bad=1
    fi
  done < <(cd "$src" && grep -nH -E '^[[:space:]]*#[[:space:]]*include[[:space:]]*"' "$dir"/*.hpp "$dir"/*.cpp 2>/dev/null || true)
done
# Every folder with sources is in the table (a new folder must say where it sits).
for d in "$src"/*/; do
  d=$(basename "$d")
  case $d in build*|tests|perf|docs|scripts|examples|results|cmake) continue ;; esac
  compgen -G "$src/$d/*.[ch]pp" > /dev/null || continue
  [[ -v allowed[$d] ]] || { echo "folder $d/ holds sources but is not in the layer table"; bad=1; }
done
if (( bad )); then echo "layers: FAILED"; exit 1; fi
echo "layers: every include goes downwards (${#allowed[@]} folders)"

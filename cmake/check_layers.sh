#!/bin/sh
# cmake/check_layers.sh SOURCE_DIR: the layers run one way, pipeline/ <- hal/ <- firmware-app/
# (and web/, bench/, tests/ above them). Fails (exit 1, naming file and line) when
#   pipeline/  includes anything of hal/, firmware-app/ or web/ (pure compute: Eigen and std only)
#   hal/       includes anything of firmware-app/ or web/
# Run by the build itself (the check_layers target is part of `all`), so an include that runs
# back up breaks the build where it is made.
src=${1:-.}
status=0
check() {  # check DIR PATTERN WHAT
    for f in "$src/$1"/*.hpp "$src/$1"/*.cpp "$src/$1"/*/*.hpp "$src/$1"/*/*.cpp; do
        [ -f "$f" ] || continue
        hits=$(grep -nE "^[[:space:]]*#[[:space:]]*include[[:space:]]*\"($2)/" "$f") || continue
        echo "$hits" | while IFS= read -r line; do
            echo "${f#"$src"/}:${line%%:*}: $1/ must not include $3: ${line#*:}"
        done
        status=1
    done
}
check pipeline 'hal|firmware-app|web' 'hal/, firmware-app/ or web/ (layers: pipeline <- hal <- firmware-app)'
check hal 'firmware-app|web' 'firmware-app/ or web/ (layers: pipeline <- hal <- firmware-app)'
exit $status

#!/usr/bin/env bash
# tests/check_requirements.sh SOURCE_DIR: ctest `test_requirements`.
# 1. Every entry of tests/requirements.txt is present on this machine and owned by a package
#    that scripts/deps.sh --test installs, is pulled in by one of those, or is part of Debian's
#    required base (Essential or Priority required: what a minimal debootstrap has).
# 2. The tests use nothing the list lacks: Python imports outside the standard library, and the
#    tools they look up (`command -v X`, `for t in ...; do command -v $t`, shutil.which("X"),
#    findOnPath("X")) must all be listed.
# Prints every problem, exit 1 if there is one.
set -uo pipefail
src=${1:-$(cd "$(dirname "$0")/.." && pwd)}
req=$src/tests/requirements.txt
problems=0
problem() { echo "test_requirements: $*"; problems=$((problems + 1)); }

mapfile -t listed < <("$src/scripts/deps.sh" --test --list)
# The packages deps.sh names and everything installed that they depend on, recursively.
declare -A provided=()
while read -r p; do provided[$p]=1; done < <(
    apt-cache depends --recurse --installed --no-recommends --no-suggests --no-conflicts \
        --no-breaks --no-replaces --no-enhances "${listed[@]}" 2>/dev/null | grep -v '^ ' | sort -u)
for p in "${listed[@]}"; do provided[$p]=1; done

# owner PATH: the package that ships PATH (Debian 12's merged /usr: also tried without /usr).
owner() {
    local f o
    f=$(readlink -f "$1")
    for c in "$f" "${f#/usr}" "/usr$f" "$1"; do
        o=$(dpkg -S "$c" 2>/dev/null | head -1) && { echo "${o%%:*}"; return 0; }
    done
    return 1
}
check_owner() {  # check_owner NAME PATH
    local pkg
    pkg=$(owner "$2") || { problem "$1 ($2) belongs to no Debian package (installed by hand?)"; return; }
    pkg=${pkg%%,*}
    [ -n "${provided[$pkg]:-}" ] && return
    case "$(dpkg-query -W -f='${Essential} ${Priority}' "$pkg" 2>/dev/null)" in
        yes*|*required) return ;;
    esac
    problem "$1 comes from Debian package $pkg, which scripts/deps.sh --test does not install"
}

declare -A known=()
while read -r kind name _; do
    case $kind in ''|'#'*) continue ;; esac
    known[$name]=1
    case $kind in
        command)
            path=$(command -v "$name") || { problem "command $name is not installed"; continue; }
            check_owner "$name" "$path" ;;
        file)
            [ -e "$name" ] || { problem "$name does not exist"; continue; }
            check_owner "$name" "$name" ;;
        python)
            path=$(/usr/bin/python3 -c "import $name, sys; sys.stdout.write($name.__file__)" 2>/dev/null) ||
                { problem "Python module $name cannot be imported by /usr/bin/python3"; continue; }
            check_owner "python module $name" "$path" ;;
        *) problem "requirements.txt: unknown kind '$kind' for $name" ;;
    esac
done < "$req"

# What the tests use, read from their sources.
scripts=$(cd "$src" && git ls-files tests scripts 2>/dev/null || find tests scripts -type f)
cd "$src"
stdlib=$(/usr/bin/python3 -c 'import sys; print("\n".join(sys.stdlib_module_names))' 2>/dev/null)
used=$( {
    for f in $scripts; do
        case $f in
            tests/check_requirements.sh) ;;  # its own patterns are not uses
            *.py)
                sed -n 's/^[[:space:]]*import \([A-Za-z0-9_]*\).*/python \1/p; s/^[[:space:]]*from \([A-Za-z0-9_]*\) import.*/python \1/p' "$f"
                sed -n 's/.*shutil\.which("\([^"]*\)").*/command \1/p' "$f" ;;
            *.sh|*/run|*.cpp|*.hpp)
                grep -o 'command -v [A-Za-z0-9_.+-]*' "$f" | awk '{print "command", $3}'
                grep -o 'for t in [^;]*; do *command -v' "$f" | sed 's/^for t in //; s/;.*//' |
                    tr ' ' '\n' | grep -v '^$' | sed 's/^/command /'
                grep -o 'findOnPath("[^"]*")' "$f" | sed 's/findOnPath("\(.*\)")/command \1/' ;;
        esac
    done
} | sort -u)
while read -r kind name; do
    [ -n "$name" ] || continue
    case $kind in
        python) grep -qx "$name" <<<"$stdlib" && continue ;;
    esac
    [ -n "${known[$name]:-}" ] && continue
    [ -n "${known[/usr/bin/$name]:-}" ] && continue
    # The build's own tools are deps.sh's base list; a test may look them up without a listing.
    case $name in cmake|ctest|ninja|git|g++|c++|pkg-config|sudo|id|'$t') continue ;; esac
    problem "a test uses $kind '$name', which tests/requirements.txt does not list"
done <<<"$used"

[ $problems -eq 0 ] || { echo "test_requirements: $problems problem(s); add the package to scripts/deps.sh --test and the entry to tests/requirements.txt"; exit 1; }
echo "test_requirements: $(grep -c '^[a-z]' "$req") requirements, all from packages scripts/deps.sh --test installs"

#!/usr/bin/env bash
# Side-by-side benchmark: quadbatch (CPU backend) against Crazyflow (JAX on the CPU) and,
# optionally, RotorPy, on this machine. See benches/peers/README.md.
#
#   benches/peers/run.sh [--venv DIR] [--rotorpy] [--no-build] [-- peers.py options...]
#
# --venv DIR   where to create (or reuse) the peers' virtual environment; default: a new
#              temporary directory, removed at the end. Keep it outside the repository.
# --python PY  the interpreter that creates the venv (Python >= 3.11; default python3).
# --rotorpy    also install and time RotorPy.
# --no-build   do not run `cargo build --release` (use the existing target/release/quadbatch).
# Everything after `--` goes to peers.py (run `python3 benches/peers/peers.py --help`), e.g.
#   benches/peers/run.sh -- --drones 1,1024 --integrators rk4 --min-time 1
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
venv=""
python="python3"
rotorpy=0
build=1
while [[ $# -gt 0 ]]; do
    case "$1" in
        --venv) venv="$2"; shift 2 ;;
        --python) python="$2"; shift 2 ;;
        --rotorpy) rotorpy=1; shift ;;
        --no-build) build=0; shift ;;
        --) shift; break ;;
        -h|--help) sed -n '2,13p' "${BASH_SOURCE[0]}"; exit 0 ;;
        *) echo "unknown option: $1 (peers.py options go after --)" >&2; exit 2 ;;
    esac
done

cleanup=0
if [[ -z "$venv" ]]; then
    venv="$(mktemp -d "${TMPDIR:-/tmp}/quadbatch-peers.XXXXXX")"
    cleanup=1
fi
case "$(cd "$(dirname "$venv")" 2>/dev/null && pwd)/" in
    "$repo"/*) echo "refusing to create the venv inside the repository: $venv" >&2; exit 2 ;;
esac
if [[ $cleanup -eq 1 ]]; then trap 'rm -rf "$venv"' EXIT; fi

if [[ ! -x "$venv/bin/python" ]]; then
    echo "== creating venv $venv" >&2
    "$python" -m venv "$venv"
fi
py="$venv/bin/python"
"$py" -c 'import sys; assert sys.version_info >= (3, 11), "Crazyflow needs Python >= 3.11"'

# Pinned peers; every other package pinned by constraints.txt (PyPI only).
echo "== installing peers from PyPI" >&2
"$py" -m pip install --quiet --upgrade pip
pkgs=("crazyflow==0.4.0")
if [[ $rotorpy -eq 1 ]]; then pkgs+=("rotorpy==3.0.0"); fi
"$py" -m pip install --quiet -c "$here/constraints.txt" "${pkgs[@]}"

if [[ $build -eq 1 ]]; then
    echo "== cargo build --release" >&2
    (cd "$repo" && cargo build --release)
fi
target="${CARGO_TARGET_DIR:-$repo/target}"
qb="$target/release/quadbatch"
[[ -x "$qb" ]] || { echo "no quadbatch binary at $qb" >&2; exit 1; }

extra=()
if [[ $rotorpy -eq 1 ]]; then extra+=(--rotorpy); fi
echo "== running" >&2
"$py" "$here/peers.py" --quadbatch "$qb" --python "$py" "${extra[@]}" "$@"

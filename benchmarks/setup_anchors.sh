#!/usr/bin/env bash
# Create the benchmark anchors' environments under benchmarks/.anchors/ (git-ignored).
#
# The anchors are other Python bond-graph packages that hybond is measured against.
# They are never project dependencies: each gets its own venv so that their pinned
# sympy/numpy versions cannot conflict with each other or with hybond's.
#
#   bondgraphtools  BondGraphTools 0.4.6  Python 3.11
#   bondgraph       bondgraph 0.2.0       Python 3.11 (run with SYMPY_CACHE_SIZE=100000)
#   pybondgraph     pybondgraph 0.4.1     Python 3.13 (requires >= 3.13)
#
# Idempotent: an env whose package already imports is left alone.  Override the
# interpreters with PY311=... and PY313=...; pass anchor names to set up only those.
set -uo pipefail
cd "$(dirname "$0")"
ROOT="$PWD/.anchors"
PY311=${PY311:-$(command -v python3.11 || echo "$HOME/.pyenv/versions/3.11.7/bin/python")}
PY313=${PY313:-$HOME/.pyenv/versions/3.13.0/bin/python}
mkdir -p "$ROOT"

# name  interpreter  pip requirement  import name
ANCHORS=(
  "bondgraphtools|$PY311|BondGraphTools==0.4.6|BondGraphTools"
  "bondgraph|$PY311|bondgraph==0.2.0|bondgraph"
  "pybondgraph|$PY313|pybondgraph==0.4.1|pyBondGraph"
)

want() {  # no arguments: every anchor; else only the named ones
  [ $# -eq 0 ] && return 0
  local n
  for n in "${@:2}"; do [ "$n" = "$1" ] && return 0; done
  return 1
}

pipq() {  # quiet pip install; drop the noise about unused local index locations
  local env=$1; shift
  "$env/bin/python" -m pip install -q --disable-pip-version-check "$@" 2> >(grep -v 'is ignored: it is neither' >&2)
}

status=0
for arg in "$@"; do
  case " bondgraphtools bondgraph pybondgraph " in
    *" $arg "*) ;;
    *) echo "unknown anchor '$arg' (known: bondgraphtools bondgraph pybondgraph)" >&2; exit 2 ;;
  esac
done
for spec in "${ANCHORS[@]}"; do
  IFS='|' read -r name py req mod <<<"$spec"
  if [ $# -gt 0 ] && ! want "$name" "$@"; then continue; fi
  env="$ROOT/$name"
  # Import from a neutral directory: run from benchmarks/ a local `bondgraph`
  # package (hybond's) could shadow the anchor's.
  if [ -x "$env/bin/python" ] && (cd / && "$env/bin/python" -c "import $mod") >/dev/null 2>&1; then
    echo "[$name] ready ($env)"
    continue
  fi
  if [ ! -x "$py" ]; then
    echo "[$name] interpreter not found: $py (set PY311/PY313)" >&2
    status=1
    continue
  fi
  echo "[$name] creating $env with $("$py" --version 2>&1)"
  rm -rf "$env"
  if "$py" -m venv "$env" \
     && pipq "$env" --upgrade pip \
     && pipq "$env" "$req" \
     && (cd / && "$env/bin/python" -c "import $mod"); then
    echo "[$name] installed $req"
  else
    echo "[$name] FAILED to install $req" >&2
    status=1
  fi
done
exit $status

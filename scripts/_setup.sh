# Shared set-up of scripts/reproduce and scripts/test (sourced, not run).
#
# Creates or reuses the project's virtual environment and installs the package with its
# extras into it, only when something the install depends on has changed since the last
# successful install: pyproject.toml, this set-up script, the Python interpreter and the
# checkout's path (an editable install points at it). The fingerprint of those is written
# into the venv only after the install succeeded, so an interrupted install is redone.
#
# Environment:
#   T3KR_VENV    the venv's folder (default: .venv in the checkout)
#   T3KR_PYTHON  the interpreter to build it with (default: python3.11, else python3 >= 3.11)
#   T3KR_CONSTRAINTS  the pinned versions (default: requirements/constraints.txt; scripts/update-constraints
#                points it at an empty file to try the newest releases)
#
# Every package is installed at the version of requirements/constraints.txt (pip -c): the tool chain the
# suite was last run with. scripts/update-constraints tries the newest versions and rewrites it.
#
# After the install, `t3kr precompile` compiles numba's kernels once in the venv itself (not in
# pip's isolated build environment, which would need every runtime dependency installed twice).

set -euo pipefail

T3KR_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
T3KR_VENV=${T3KR_VENV:-$T3KR_ROOT/.venv}
T3KR_CONSTRAINTS=${T3KR_CONSTRAINTS:-$T3KR_ROOT/requirements/constraints.txt}

say() { printf 't3kr set-up: %s\n' "$*" >&2; }
die() { printf 't3kr set-up: error: %s\n' "$*" >&2; exit 2; }

# Run a command as root: directly when we are root, through sudo when it needs no password.
as_root() {
  if [ "$(id -u)" -eq 0 ]; then
    "$@"
  elif command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
    sudo -n "$@"
  else
    return 1
  fi
}

# Install Debian packages quietly; the log is kept only when it fails.
apt_install() {
  local log
  log=$(mktemp)
  if ! { as_root apt-get update -q && DEBIAN_FRONTEND=noninteractive as_root apt-get install -y -q "$@"; } >"$log" 2>&1; then
    tail -n 20 "$log" >&2
    rm -f "$log"
    return 1
  fi
  rm -f "$log"
}

find_python() {
  local candidate
  for candidate in ${T3KR_PYTHON:-} python3.11 python3; do
    if command -v "$candidate" >/dev/null 2>&1 &&
      "$candidate" -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
      command -v "$candidate"
      return 0
    fi
  done
  return 1
}

fingerprint() {
  {
    printf '%s\n' "$T3KR_ROOT"
    "$T3KR_VENV/bin/python" -c 'import sys; print(sys.version)'
    cat "$T3KR_ROOT/pyproject.toml" "$T3KR_ROOT/scripts/_setup.sh" "$T3KR_CONSTRAINTS"
  } | sha256sum | cut -d' ' -f1
}

# Make sure $T3KR_VENV holds the package and its extras ("dev" by default).
ensure_venv() {
  local extras=${1:-dev} python stamp="$T3KR_VENV/.t3kr-installed"
  if [ ! -x "$T3KR_VENV/bin/python" ] || ! "$T3KR_VENV/bin/python" -c '' 2>/dev/null; then
    python=$(find_python) || die "Python >= 3.11 is required (tried \$T3KR_PYTHON, python3.11, python3)"
    [ -e "$T3KR_VENV" ] && { say "removing the broken venv $T3KR_VENV"; rm -rf "$T3KR_VENV"; }
    if ! "$python" -c 'import ensurepip, venv' 2>/dev/null; then
      # Debian's Python ships venv's pip bootstrap as a separate package
      local pkg
      pkg="python$("$python" -c 'import sys; print("%d.%d" % sys.version_info[:2])')-venv"
      say "$python cannot create a venv; installing Debian's $pkg"
      apt_install "$pkg" || die "cannot install $pkg (needs root or passwordless sudo); install it, then run this again"
    fi
    say "creating the venv $T3KR_VENV with $("$python" --version)"
    "$python" -m venv "$T3KR_VENV"
  fi
  if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$(fingerprint)" ]; then
    return 0  # nothing the install depends on has changed
  fi
  say "installing t3kr-pin[$extras] into $T3KR_VENV (first time ~1-2 min, then the kernels compile; log: $T3KR_VENV/install.log)"
  local start=$SECONDS
  if ! { "$T3KR_VENV/bin/python" -m pip install -q -c "$T3KR_CONSTRAINTS" --upgrade pip &&
    "$T3KR_VENV/bin/python" -m pip install -c "$T3KR_CONSTRAINTS" -e "$T3KR_ROOT[$extras]"; } >"$T3KR_VENV/install.log" 2>&1; then
    tail -n 25 "$T3KR_VENV/install.log" >&2
    die "the install failed (the whole log: $T3KR_VENV/install.log)"
  fi
  say "installed in $((SECONDS - start)) s"
  # a reinstall may follow a change of the package's layout: numba unpickles a stale cache index
  # (whose types name moved modules) before it checks it, and fails; so the tree's cache starts afresh
  find "$T3KR_ROOT/t3kr_pin" "$T3KR_ROOT/control" "$T3KR_ROOT/trajectories" -path '*/__pycache__/*' \
    \( -name '*.nbi' -o -name '*.nbc' -o -name 't3kr-*.ok' \) -delete 2>/dev/null || true
  # numba's kernels compiled once, in this environment (the cache goes beside the installed sources)
  if ! "$T3KR_VENV/bin/t3kr" precompile; then
    say "precompiling failed; the first t3kr command will compile what it needs (and say so)"
  fi
  fingerprint >"$stamp"
}

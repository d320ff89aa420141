#!/usr/bin/env bash
# The test command (README): installs what the tests need, checks formatting and clippy, builds, then
# runs `cargo test` offline in a fresh network namespace that has only loopback (docs/testing.md).
# Everything is built in the release profile, the one `cargo run --release -- run` uses, so the main
# job and the tests compile the dependency tree once between them. Extra arguments go to `cargo test`,
# e.g. `bash scripts/test.sh coupled_dump_physics::` (one file of the suite).
#
# Needs: cargo; Debian packages util-linux (unshare), iproute2 (ip), fonts-dejavu-core (figures),
# make and perl (the build compiles OpenSSL, for DDS Security) and a Python 3 with venv; installed
# with apt-get when run as root, otherwise named with the command that installs them. The Python
# readers (tests/python/requirements.txt) go into a virtual environment under target/pyenv. As a
# normal user the namespace is a user + network namespace (`unshare -rn`).
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"

have() { command -v "$1" >/dev/null 2>&1; }
stop() { printf 'scripts/test.sh: %s\n' "$*" >&2; exit 1; }

have cargo || stop "cargo is not on PATH: install Rust 1.95 (rustup) first"
cargo fmt --version >/dev/null 2>&1 || stop "rustfmt is missing: rustup component add rustfmt"
cargo clippy --version >/dev/null 2>&1 || stop "clippy is missing: rustup component add clippy"
have python3 || stop "python3 is missing: apt-get install python3 python3-venv"

# 1. System packages.
pkgs=()
have unshare || pkgs+=(util-linux)
have ip || pkgs+=(iproute2)
[ -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ] || [ -f /usr/share/fonts/TTF/DejaVuSans.ttf ] \
  || pkgs+=(fonts-dejavu-core)
python3 -c 'import venv, ensurepip' >/dev/null 2>&1 || pkgs+=(python3-venv)
have make || pkgs+=(make)
perl -MIPC::Cmd -e 1 >/dev/null 2>&1 || pkgs+=(perl)
if [ ${#pkgs[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && have apt-get; then
    echo "installing ${pkgs[*]} (apt-get)"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${pkgs[@]}" >/dev/null
  else
    stop "missing ${pkgs[*]}: install them with: sudo apt-get install ${pkgs[*]}"
  fi
fi

# 2. The independent readers and peers, in a virtual environment (a system pip may refuse to install).
venv=target/pyenv
req=tests/python/requirements.txt
stamp="$venv/.requirements"
if ! [ -x "$venv/bin/python3" ] || ! cmp -s "$req" "$stamp"; then
  echo "setting up $venv (pip install -r $req)"
  mkdir -p target
  python3 -m venv "$venv" || stop "python3 -m venv failed: apt-get install python3-venv"
  "$venv/bin/python3" -m pip install -q --disable-pip-version-check -r "$req" \
    || stop "pip could not install $req (the tests need: $(tr '\n' ' ' < "$req"))"
  cp "$req" "$stamp"
fi
export PATH="$PWD/$venv/bin:$PATH"

# 3. The lint gate, before any time goes into the suite: formatting, then clippy on every target.
cargo fmt --check || stop "cargo fmt --check failed: run cargo fmt and commit the result"
cargo clippy --release --all-targets -- -D warnings || stop "cargo clippy found warnings (above)"

# 4. Build outside the namespace (it has no registry access), then test inside it.
cargo build --release --features checked --tests --bins --examples
if [ "$(id -u)" = 0 ]; then ns=(unshare --net); else ns=(unshare -rn); fi
"${ns[@]}" true 2>/dev/null || stop "'${ns[*]}' is not allowed here: user namespaces may be off \
(sysctl kernel.unprivileged_userns_clone=1, or AppArmor's kernel.apparmor_restrict_unprivileged_userns=0), or run as root"
# The tests write their folders (runs, recordings, logs) under a temp dir of this run's own: removed
# when every test passed, kept for inspection (and named) when one failed.
scratch="$(mktemp -d "${TMPDIR:-/tmp}/dumpsim-tests.XXXXXX")"
status=0
TMPDIR="$scratch" "${ns[@]}" sh -c 'ip link set lo up && exec cargo test --release --features checked --offline "$@"' sh "$@" \
  || status=$?
if [ "$status" = 0 ]; then
  rm -rf "$scratch"
else
  echo "scripts/test.sh: the tests' folders are kept in $scratch" >&2
fi
exit "$status"

# Shared by the install tests: run a command as a user of an installed hipnav would, with the source checkout and
# the build folder out of reach (a private mount namespace lays an empty tmpfs over them), an empty current
# directory, a clean environment and a home folder of its own.
#   run_installed WORK COMMAND...   (WORK/home and WORK/cwd are made; what is hidden is $HIPNAV_HIDE, colon-separated)

# prepare NAME BUILD_DIR SOURCE_DIR: sets build, source and a temporary work folder (removed on exit), and what
# run_installed hides. unshare -m needs root or a user namespace; without either the test cannot hide the checkout:
# skipped (77).
prepare() {
  if ! unshare -m true 2>/dev/null && ! unshare -rm true 2>/dev/null; then
    echo "SKIP: no mount namespaces here (unshare -m, unshare -rm): cannot hide the checkout from the installed programs"
    exit 77
  fi
  build=$(realpath "$2"); source=$(realpath "$3")
  work=$(mktemp -d "${TMPDIR:-/tmp}/hipnav-$1-XXXXXX")
  trap 'rm -rf "$work"' EXIT
  export HIPNAV_HIDE="$build:$source"  # the build folder first: it may lie inside the checkout
}

run_installed() {
  local work=$1; shift
  mkdir -p "$work/home" "$work/cwd"
  local hide="" folder
  IFS=: read -ra folders <<< "$HIPNAV_HIDE"
  for folder in "${folders[@]}"; do hide+="mount -t tmpfs hidden '$folder' && "; done
  local as_root=-m
  unshare -m true 2>/dev/null || as_root=-rm
  (cd "$work/cwd" && env -i PATH=/usr/bin:/bin HOME="$work/home" LANG=C.UTF-8 \
     unshare $as_root sh -c "$hide exec \"\$@\"" run "$@")
}

# Fails the test with a message.
fail() { echo "FAIL: $*"; exit 1; }

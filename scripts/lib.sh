# Shared by the scripts: section headers and a quiet cmake configure.
step() { printf '\n=== %s\n' "$*"; }

# configure BUILD_DIR [cmake options...]: configures quietly, shows the log only on failure.
configure() {
  local dir=$1; shift
  local log
  if ! log=$(cmake -S . -B "$dir" -G Ninja "$@" 2>&1); then
    echo "$log" >&2
    echo "configuring $dir failed" >&2
    exit 1
  fi
}

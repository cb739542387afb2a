# Shared by the scripts: section headers and a quiet cmake configure.

# step TITLE: a section header that also says how long the previous section took, so that a
# slow CI run shows where its minutes went.
step_started_s=$SECONDS
step_title=""
step() {
  if [[ -n $step_title ]]; then
    printf '=== %s: %d s\n' "$step_title" $((SECONDS - step_started_s))
  fi
  step_title=$*
  step_started_s=$SECONDS
  printf '\n=== %s\n' "$*"
}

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

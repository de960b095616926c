# Shell helpers shared by the scripts in this folder (sourced, not run).

# Runs "$@" as root: directly when already root, else through sudo.
as_root() {
    if [[ $(id -u) -eq 0 ]]; then
        "$@"
    elif command -v sudo > /dev/null; then
        sudo "$@"
    else
        echo "$(basename "$0"): '$*' needs root rights and sudo is not available" >&2
        return 1
    fi
}

#!/usr/bin/env bash
# Makes a private MeshLab in TREE that loads the system's plugins plus the given ones, with
# no write into system folders:
#
#   bash meshlab_plugin/private-meshlab.sh TREE PLUGIN.so...
#   TREE/bin/meshlab           (or TREE/bin/meshlabserver)
#
# MeshLab 2020.09 has no plugin search path setting: Debian's build (its patch
# 22_find-plugins) loads the plugins of ../lib/<multiarch>/meshlab/plugins seen from the real
# path of its executable (qApp->applicationDirPath()). So the
# executables are copied (a symlink would resolve to /usr/bin), libmeshlab-common.so and every
# system plugin are symlinked, and the given plugins are symlinked next to them (a rebuilt
# plugin is picked up without running this again). Idempotent.
set -euo pipefail

if (($# < 2)); then
    echo "usage: $0 TREE PLUGIN.so..." >&2
    exit 2
fi
tree="$1"
shift

system_bin="$(dirname "$(readlink -f "$(command -v meshlabserver)")")"
common="$(ldd "$system_bin/meshlabserver" | awk '$1 == "libmeshlab-common.so" {print $3}')"
if [[ ! -f "$common" ]]; then
    echo "private-meshlab: libmeshlab-common.so of $system_bin/meshlabserver not found" >&2
    exit 1
fi
system_lib="$(dirname "$common")"
# The executables find libmeshlab-common.so through their RUNPATH, relative to $ORIGIN:
# keep the system's layout (bin/ and lib/<multiarch>/meshlab/) below TREE.
relative_lib="$(realpath --relative-to="$(dirname "$system_bin")" "$system_lib")"
lib="$tree/$relative_lib"
plugins="$lib/plugins"

mkdir -p "$tree/bin" "$plugins"
for program in meshlab meshlabserver; do
    if [[ -x "$system_bin/$program" ]] && ! cmp -s "$system_bin/$program" "$tree/bin/$program"; then
        cp "$system_bin/$program" "$tree/bin/$program"
    fi
done
ln -sfn "$common" "$lib/libmeshlab-common.so"
for plugin in "$system_lib"/plugins/*.so; do
    ln -sfn "$plugin" "$plugins/$(basename "$plugin")"
done
for plugin in "$@"; do
    ln -sfn "$(realpath "$plugin")" "$plugins/$(basename "$plugin")"
done

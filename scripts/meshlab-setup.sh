#!/usr/bin/env bash
# Prepares a Debian machine for building and testing the MeshLab plugin (meshlab_plugin/):
#
#   bash scripts/meshlab-setup.sh [DEST]
#
# 1. installs the Debian packages it needs when any is missing (MeshLab 2020.09 itself, Qt 5,
#    GLEW, Eigen, Xvfb, dpkg-dev), as root or through sudo;
# 2. makes apt know Debian's source packages when it does not yet: the system's deb822
#    entry (/etc/apt/sources.list.d/debian.sources) is copied with `Types: deb-src` (or the
#    `deb` lines of a one-line /etc/apt/sources.list as `deb-src` lines);
# 3. unpacks Debian's meshlab source package into DEST (default: build/meshlab-source in the
#    repository, which git ignores): Debian ships MeshLab's program and libmeshlab-common.so
#    but not its headers, which the plugin compiles against.
#
# Result: DEST/src/common/interfaces.h and DEST/vcglib/ (DEST is what the CMake option
# GISD_MESHLAB_SOURCE_DIR wants). Idempotent: returns within a second when all is done.
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
dest="${1:-$repo/build/meshlab-source}"

# vcglib's matrix44.h needs Eigen, GLEW's header needs GLU (pulled by libglew-dev);
# xvfb + xauth run meshlabserver headless (it needs a GL context).
packages=(meshlab g++ cmake qtbase5-dev libqt5opengl5-dev libqt5xmlpatterns5-dev libglew-dev
    libeigen3-dev xvfb xauth dpkg-dev)
sources_list=/etc/apt/sources.list.d/debian.sources
deb_src_list=/etc/apt/sources.list.d/gisd-deb-src.sources

# shellcheck source=lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

missing=()
for package in "${packages[@]}"; do
    if ! dpkg -s "$package" 2> /dev/null | grep -q '^Status: install ok installed'; then
        missing+=("$package")
    fi
done

stamp="$dest/.gisd-meshlab-source"
meshlab_version="$(dpkg-query -W -f '${source:Version}' meshlab 2> /dev/null || true)"
if ((${#missing[@]} == 0)) && [[ -f "$stamp" && "$(cat "$stamp")" == "meshlab $meshlab_version" ]]; then
    echo "meshlab-setup: packages present, $dest holds meshlab $meshlab_version"
    exit 0
fi

# A deb-src entry, unless apt already has one (in any list, one-line or deb822 format).
have_deb_src() {
    grep -rqsE '^[[:space:]]*(deb-src[[:space:]]|Types:.*deb-src)' \
        /etc/apt/sources.list /etc/apt/sources.list.d/
}
need_update=$((${#missing[@]} > 0))
if ! have_deb_src; then
    if [[ -f "$sources_list" ]]; then
        echo "meshlab-setup: adding $deb_src_list (a copy of $sources_list with Types: deb-src)"
        sed -E 's/^Types:.*/Types: deb-src/' "$sources_list" |
            as_root tee "$deb_src_list" > /dev/null
    elif grep -qsE '^deb[[:space:]]' /etc/apt/sources.list; then
        echo "meshlab-setup: adding ${deb_src_list%.sources}.list (the deb lines of" \
            "/etc/apt/sources.list as deb-src)"
        sed -nE 's/^deb([[:space:]])/deb-src\1/p' /etc/apt/sources.list |
            as_root tee "${deb_src_list%.sources}.list" > /dev/null
    else
        echo "meshlab-setup: no deb-src entry and no apt source to derive one from;" \
            "add a deb-src entry for Debian's main archive to apt's sources" >&2
        exit 1
    fi
    need_update=1
fi
if ! apt-cache showsrc meshlab 2> /dev/null | grep -q '^Package: meshlab'; then
    need_update=1
fi
if ((need_update)); then
    as_root apt-get update
fi

if ((${#missing[@]})); then
    echo "meshlab-setup: installing ${missing[*]}"
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
        "${missing[@]}"
    meshlab_version="$(dpkg-query -W -f '${source:Version}' meshlab)"
fi

if [[ -f "$stamp" && "$(cat "$stamp")" == "meshlab $meshlab_version" ]]; then
    exit 0
fi
# Replace an older unpacking, but never a folder this script did not fill.
if [[ -e "$dest" && ! -f "$stamp" && -n "$(ls -A "$dest")" ]]; then
    echo "meshlab-setup: $dest exists and was not made by this script; not touching it" >&2
    exit 1
fi

# The source of the installed version (its headers must match libmeshlab-common.so).
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
# apt drops privileges to the _apt user for downloads; let it write the work folder.
chmod 0777 "$work"
echo "meshlab-setup: apt-get source meshlab=$meshlab_version"
(cd "$work" && apt-get source -q "meshlab=$meshlab_version" > apt-source.log) || {
    cat "$work/apt-source.log" >&2
    exit 1
}
unpacked="$(find "$work" -mindepth 1 -maxdepth 1 -type d -name 'meshlab-*')"
if [[ ! -f "$unpacked/src/common/interfaces.h" || ! -d "$unpacked/vcglib" ]]; then
    echo "meshlab-setup: the source package has no src/common/interfaces.h or vcglib/" >&2
    exit 1
fi
rm -rf "$dest"
mkdir -p "$(dirname "$dest")"
mv "$unpacked" "$dest"
echo "meshlab $meshlab_version" > "$stamp"
echo "meshlab-setup: $dest holds meshlab $meshlab_version"

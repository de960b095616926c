#!/usr/bin/env bash
# Extracts CGAL's data set (meshes, point sets, ...) from Debian's libcgal-demo package into
# DEST (default: data/cgal in the repository), without installing the package: installing
# it would pull ~600 MB of Qt, while the .deb alone is a 24 MB download.
#
#   bash scripts/fetch-cgal-data.sh [DEST]
#
# Result: DEST/meshes/elephant.off, DEST/meshes/armadillo.off, DEST/points_3/building.ply, ...
# Idempotent: does nothing when DEST already holds the data of the same package version.
# Needs apt-get and dpkg-deb (any Debian/Ubuntu); no root rights.
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
dest="${1:-$repo/data/cgal}"
package=libcgal-demo
# Path of the data archive inside the package (Debian bookworm, CGAL 5.5).
member=./usr/share/doc/libcgal-dev/data.tar.gz

version="$(apt-cache policy "$package" | awk '/Candidate:/ {print $2}')"
if [[ -z "$version" || "$version" == "(none)" ]]; then
    echo "fetch-cgal-data: package $package is unknown to apt; run 'apt-get update' first" >&2
    exit 1
fi

stamp="$dest/.gisd-fetched"
if [[ -f "$stamp" && "$(cat "$stamp")" == "$package $version" ]]; then
    echo "fetch-cgal-data: $dest already holds $package $version"
    exit 0
fi

# Replace an older extraction, but never a folder this script did not fill.
if [[ -e "$dest" && ! -f "$stamp" && -n "$(ls -A "$dest")" ]]; then
    echo "fetch-cgal-data: $dest exists and was not made by this script; not touching it" >&2
    exit 1
fi

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
# apt drops privileges to the _apt user for downloads; let it write the work folder.
chmod 0777 "$work"

echo "fetch-cgal-data: downloading $package $version"
(cd "$work" && apt-get download -q "$package=$version")
deb="$(ls "$work"/*.deb)"

# Only the data archive is taken out of the package; its top folder `data/` is dropped.
mkdir "$work/out"
dpkg-deb --fsys-tarfile "$deb" | tar -xO "$member" | tar -xz -C "$work/out" --strip-components=1
echo "$package $version" > "$work/out/.gisd-fetched"

rm -rf "$dest"
mkdir -p "$(dirname "$dest")"
mv "$work/out" "$dest"
echo "fetch-cgal-data: extracted $(find "$dest" -type f | wc -l) files into $dest"

#!/usr/bin/env bash
# Downloads Debian's LIGGGHTS source tarball (liggghts_3.8.0+repack1.orig.tar.xz) into DEST_DIR.
#
# The machine's apt sources usually list binary packages only ("deb"). We derive the matching
# "deb-src" entries from them at run time and use them through a private apt configuration, so
# that nothing in /etc/apt changes and no host name is written anywhere.
#
# Only the upstream tarball is needed. Debian's patch tarball may be missing on the mirror, in
# which case apt-get exits non-zero although the tarball arrived: we judge by the file. The
# caller (CMake) verifies its SHA-256 before using it.
#
# Usage: fetch-liggghts-source.sh DEST_DIR
set -euo pipefail

dest_dir=${1:?usage: fetch-liggghts-source.sh DEST_DIR}
tarball=liggghts_3.8.0+repack1.orig.tar.xz
package=liggghts

work=$(mktemp -d "${TMPDIR:-/tmp}/flexchain-apt.XXXXXX")
trap 'rm -rf "$work"' EXIT
mkdir -p "$work/sources.list.d" "$work/lists/partial" "$work/cache/archives/partial" "$work/download"

# deb822 files: every stanza of "Types: deb" gains a deb-src twin.
shopt -s nullglob
for file in /etc/apt/sources.list.d/*.sources; do
  sed -E 's/^Types:[[:space:]]+deb([[:space:]]|$)/Types: deb-src\1/' "$file" \
    > "$work/sources.list.d/$(basename "$file")"
done
# one-line format: every "deb ..." line gains a "deb-src ..." twin.
for file in /etc/apt/sources.list /etc/apt/sources.list.d/*.list; do
  [ -f "$file" ] || continue
  sed -n -E 's/^[[:space:]]*deb[[:space:]]+/deb-src /p' "$file" \
    > "$work/sources.list.d/$(basename "$file").list"
done

apt_options=(
  -o "Dir::Etc::SourceList=/dev/null"
  -o "Dir::Etc::SourceParts=$work/sources.list.d"
  -o "Dir::State::Lists=$work/lists"
  -o "Dir::Cache=$work/cache"
  -o "Debug::NoLocking=1"
)
# As root, apt drops to the _apt user, who cannot write into our private directories.
if [ "$(id -u)" -eq 0 ]; then
  apt_options+=(-o "APT::Sandbox::User=root")
fi

echo "-- apt-get update (deb-src entries derived from /etc/apt)"
apt-get "${apt_options[@]}" update -qq

echo "-- apt-get source --download-only $package"
(cd "$work/download" && apt-get "${apt_options[@]}" source --download-only "$package") || \
  echo "-- apt-get source exited non-zero; checking whether $tarball arrived anyway"

if [ ! -s "$work/download/$tarball" ]; then
  echo "error: apt-get source did not deliver $tarball" >&2
  exit 1
fi
mkdir -p "$dest_dir"
# Move in under a temporary name first, so that an interrupted copy is never taken as the tarball.
cp "$work/download/$tarball" "$dest_dir/$tarball.part"
mv "$dest_dir/$tarball.part" "$dest_dir/$tarball"
echo "-- fetched $dest_dir/$tarball"

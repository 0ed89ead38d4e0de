#!/usr/bin/env bash
# A base image for deploy/blueos/Dockerfile's libs stage where no registry is reachable:
# this host's sh, ldd, grep, cp, mkdir, dirname, chmod, the libraries they need and the C
# runtime a slim Debian has (libc6's and libgcc-s1's shared objects), imported as
# auv-base:local (the release builds from debian:bookworm-slim instead).
#   deploy/blueos/local-base.sh [TAG]
set -euo pipefail
tag="${1:-auv-base:local}"
here="$(cd "$(dirname "$0")" && pwd)"
"$here/engine.sh"
root="$(mktemp -d)"
trap 'rm -rf "$root"' EXIT
mkdir -p "$root/bin" "$root/tmp" "$root/etc"
for tool in bash grep cp mkdir dirname chmod cat sed ldd; do
    path="$(command -v "$tool")"
    cp -L "$path" "$root/bin/$tool"
done
ln -s bash "$root/bin/sh"
sed -i '1s|^#!.*|#!/bin/bash|' "$root/bin/ldd"
for bin in "$root"/bin/*; do
    [ -L "$bin" ] && continue
    head -c 4 "$bin" | grep -q ELF || continue
    for lib in $(ldd "$bin" | grep -o '/[^ ]*'); do
        mkdir -p "$root$(dirname "$lib")"
        cp -L "$lib" "$root$lib"
    done
done
for lib in $(dpkg -L libc6 libgcc-s1 | grep -E '/lib[^/]*\.so(\.[0-9]+)*$'); do
    [ -e "$lib" ] || continue
    mkdir -p "$root$(dirname "$lib")"
    cp -L "$lib" "$root$lib"
done
tar -C "$root" -c . | docker import --change 'ENV PATH=/bin' - "$tag" >/dev/null
echo "$tag"

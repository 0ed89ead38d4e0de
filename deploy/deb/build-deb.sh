#!/usr/bin/env bash
# The auv Debian package: the binary, the systemd units, /etc/auv (auv.env, zenoh.json5:
# conffiles, kept across upgrades), and maintainer scripts that do what
# deploy/systemd/install.sh does. Written to target/debian/auv_<version>_<arch>.deb.
#   deploy/deb/build-deb.sh [--bin PATH] [--arch ARCH]
# --bin: an auv binary already built (default: cargo build --release --bin auv);
# --arch: its dpkg architecture (default: this host's).
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=
arch=
while [ $# -gt 0 ]; do
    case "$1" in
        --bin) bin="$2"; shift 2 ;;
        --arch) arch="$2"; shift 2 ;;
        *) echo "build-deb.sh: unknown argument $1 (--bin PATH, --arch ARCH)" >&2; exit 2 ;;
    esac
done
command -v dpkg-deb >/dev/null || { echo "missing: dpkg-deb (Debian: apt-get install dpkg)" >&2; exit 1; }
if [ -z "$bin" ]; then
    cargo build --release --bin auv
    bin=target/release/auv
fi
[ -n "$arch" ] || arch="$(dpkg --print-architecture)"
version="$(sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -n1)"
root="target/debian/auv_${version}_${arch}"
rm -rf "$root"
install -d "$root/DEBIAN" "$root/usr/bin" "$root/lib/systemd/system" "$root/etc/auv" \
    "$root/usr/share/auv" "$root/usr/share/doc/auv"
"${STRIP:-strip}" -o "$root/usr/bin/auv" "$bin" 2>/dev/null || install -m 0755 "$bin" "$root/usr/bin/auv"
chmod 0755 "$root/usr/bin/auv"
# The units as install.sh installs them, with the package's path to the binary.
for u in deploy/systemd/*.service deploy/systemd/*.target; do
    sed 's|/usr/local/bin/auv|/usr/bin/auv|g' "$u" > "$root/lib/systemd/system/$(basename "$u")"
    chmod 0644 "$root/lib/systemd/system/$(basename "$u")"
done
install -m 0644 deploy/systemd/auv.env "$root/etc/auv/auv.env"
install -m 0644 deploy/zenoh/peer-loopback.json5 "$root/etc/auv/zenoh.json5"
install -m 0755 deploy/systemd/setup.sh "$root/usr/share/auv/setup.sh"
install -m 0644 LICENSE "$root/usr/share/doc/auv/copyright"
cp -r deploy/scenarios "$root/usr/share/auv/scenarios"
chmod -R u=rwX,go=rX "$root/usr/share/auv/scenarios"
for s in postinst prerm postrm; do
    install -m 0755 "deploy/deb/$s" "$root/DEBIAN/$s"
done
printf '/etc/auv/auv.env\n/etc/auv/zenoh.json5\n' > "$root/DEBIAN/conffiles"
size_kib="$(du -sk --exclude=DEBIAN "$root" | cut -f1)"
sed -e "s/@VERSION@/$version/" -e "s/@ARCH@/$arch/" -e "s/@SIZE@/$size_kib/" \
    deploy/deb/control > "$root/DEBIAN/control"
dpkg-deb --root-owner-group --build "$root" "target/debian/auv_${version}_${arch}.deb" >/dev/null
echo "target/debian/auv_${version}_${arch}.deb"

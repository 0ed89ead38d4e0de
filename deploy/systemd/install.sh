#!/usr/bin/env bash
# Install the auv units on a vehicle computer (run as root from the repository). The
# .deb (deploy/deb/build-deb.sh) does the same from a package.
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build --release --bin auv
install -m 0755 target/release/auv /usr/local/bin/auv
install -d /etc/auv
[ -f /etc/auv/auv.env ] || install -m 0644 deploy/systemd/auv.env /etc/auv/auv.env
[ -f /etc/auv/zenoh.json5 ] || install -m 0644 deploy/zenoh/peer-loopback.json5 /etc/auv/zenoh.json5
deploy/systemd/setup.sh /usr/local/bin/auv
install -m 0644 deploy/systemd/*.service deploy/systemd/*.target /etc/systemd/system/
systemctl daemon-reload
echo "installed: edit /etc/auv/auv.env, then: systemctl start auv.target"

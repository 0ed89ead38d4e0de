#!/bin/sh
# What a vehicle computer needs besides the binary and the units, run as root by
# deploy/systemd/install.sh and by the .deb's postinst: the auv user, its runs folder, the
# vehicle's signing key (made once, never replaced). /etc/auv/auv.env must be there.
#   setup.sh /path/to/auv
set -eu
auv="$1"
id auv >/dev/null 2>&1 || useradd --system --home /var/lib/auv --shell /usr/sbin/nologin auv
install -d -o auv -g auv /var/lib/auv /var/lib/auv/runs
install -d -m 0755 /etc/auv
# The vehicle's signing key (the bridge signs every sample; give monitors the .pub).
vehicle="$(sed -n 's/^AUV_VEHICLE=//p' /etc/auv/auv.env | tail -n1)"
vehicle="${vehicle:-rov1}"
if [ ! -f "/etc/auv/keys/${vehicle}.key" ]; then
    "$auv" keygen --vehicle "$vehicle" --out /etc/auv/keys
fi
chown auv:auv /etc/auv/keys "/etc/auv/keys/${vehicle}.key"

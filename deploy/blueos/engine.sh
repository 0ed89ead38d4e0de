#!/usr/bin/env bash
# A Docker engine that answers, started here if none runs: one line says what is missing.
set -euo pipefail
if ! command -v docker >/dev/null; then
    echo "missing: the docker command (Debian: apt-get install docker.io)" >&2
    exit 1
fi
docker info >/dev/null 2>&1 && exit 0
if ! command -v dockerd >/dev/null; then
    echo "missing: a running Docker engine, and no dockerd to start (Debian: apt-get install docker.io)" >&2
    exit 1
fi
log="${TMPDIR:-/tmp}/auv-dockerd.log"
# The flags of a machine without overlayfs, iptables or a bridge (a sandbox, a CI
# container); a vehicle computer's own engine runs already and is used as it is.
flags=(--storage-driver=vfs --iptables=false --bridge=none)
# A kernel with RT group scheduling (cgroup v1 cpu.rt_runtime_us) gives containers no
# real-time budget unless the engine holds one to share out.
if [ -e /sys/fs/cgroup/cpu/cpu.rt_runtime_us ]; then
    flags+=(--cpu-rt-runtime=950000)
fi
nohup dockerd "${flags[@]}" >"$log" 2>&1 &
for _ in $(seq 60); do
    docker info >/dev/null 2>&1 && exit 0
    sleep 0.5
done
echo "missing: the Docker engine did not answer within 30 s (its log: $log)" >&2
exit 1

#!/usr/bin/env bash
# The container's cost: the same stack (realtime, the paper scenario, the bridge) on this
# host and in the extension's image with its label's permissions, in PAIRS alternating
# runs (one on the host, then one in the container) on an idle machine; the CPU of each
# from the kernel: the host's rusage of the whole process tree (/usr/bin/time), the
# container's cgroup (cpuacct.usage, or cpu.stat on cgroup v2). Medians, and their ratio.
#   deploy/blueos/measure-cpu.sh [SECONDS [PAIRS]]   (default 20 s, 3 pairs; auv-blueos:test)
# AUV_MEASURE_DOCKER_FLAGS adds docker run flags (e.g. --security-opt seccomp=unconfined).
set -euo pipefail
cd "$(dirname "$0")/../.."
secs="${1:-20}"
pairs="${2:-3}"
auv=target/release/auv
[ -x "$auv" ] || { echo "missing: $auv (cargo build --release)" >&2; exit 1; }
[ -x /usr/bin/time ] || { echo "missing: /usr/bin/time (apt-get install time)" >&2; exit 1; }
command -v bc >/dev/null || { echo "missing: bc (apt-get install bc)" >&2; exit 1; }
deploy/blueos/engine.sh
docker image inspect auv-blueos:test >/dev/null 2>&1 || { echo "missing: the image auv-blueos:test (deploy/blueos/build-image.sh)" >&2; exit 1; }
out="$(mktemp -d)"
trap 'rm -rf "$out"; docker rm -f auv-measure >/dev/null 2>&1 || true' EXIT
rt=()
[ -e /sys/fs/cgroup/cpu/cpu.rt_runtime_us ] && rt=(--cpu-rt-runtime=950000)

host_run() {
    rm -rf "$out/host"
    /usr/bin/time -f "%U %S" -o "$out/host.time" "$auv" run --scenario paper --duration "$secs" --out "$out/host" >/dev/null 2>&1
    read -r u s < "$out/host.time"
    echo "$u + $s" | bc -l
}

container_run() {
    docker rm -f auv-measure >/dev/null 2>&1 || true
    # shellcheck disable=SC2086
    local cid usage=0
    cid="$(docker run -d --name auv-measure --network host --shm-size 268435456 \
        --cap-add SYS_NICE --cap-add IPC_LOCK "${rt[@]}" ${AUV_MEASURE_DOCKER_FLAGS:-} \
        --entrypoint /usr/bin/auv auv-blueos:test run --scenario paper --duration "$secs" --out /tmp/run)"
    while [ "$(docker inspect -f '{{.State.Running}}' "$cid")" = true ]; do
        if [ -r "/sys/fs/cgroup/cpuacct/docker/$cid/cpuacct.usage" ]; then
            usage="$(cat "/sys/fs/cgroup/cpuacct/docker/$cid/cpuacct.usage" 2>/dev/null | awk '{print $1 / 1e9}' || echo "$usage")"
        elif [ -r "/sys/fs/cgroup/system.slice/docker-$cid.scope/cpu.stat" ]; then
            usage="$(awk '/^usage_usec/ {print $2 / 1e6}' "/sys/fs/cgroup/system.slice/docker-$cid.scope/cpu.stat")"
        fi
        sleep 0.1
    done
    echo "$usage"
}

median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }

: > "$out/h"; : > "$out/c"
for i in $(seq "$pairs"); do
    h="$(host_run)"; c="$(container_run)"
    echo "$h" >> "$out/h"; echo "$c" >> "$out/c"
    printf 'pair %d: host %.3f s, container %.3f s\n' "$i" "$h" "$c"
done
mh="$(median < "$out/h")"; mc="$(median < "$out/c")"
printf '%-40s %8s %10s\n' "paper, realtime, ${secs} s, ${pairs} pairs" "host" "container"
printf '%-40s %8.3f %10.3f\n' "CPU, median (s)" "$mh" "$mc"
printf '%-40s %8.1f %10.1f\n' "% of one core" "$(echo "100 * $mh / $secs" | bc -l)" "$(echo "100 * $mc / $secs" | bc -l)"
printf '%-40s %19.1f%%\n' "container over host" "$(echo "100 * ($mc / $mh - 1)" | bc -l)"

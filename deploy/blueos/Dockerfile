# The auv BlueOS extension: the stack, its dashboard and the runs, in one image.
#
#   deploy/blueos/build-image.sh [--base IMAGE]     (it stages dist/<arch>/auv first)
#
# The libs stage takes the auv binary for its own architecture (dpkg's name: amd64,
# arm64, armhf) and copies it with exactly the libraries ldd names; the image is that and
# nothing else (no shell, no package manager): 40 MB or so. BASE is the stage the
# libraries come from: debian:bookworm-slim in a release, a local image where no registry
# is reachable (deploy/blueos/local-base.sh).
ARG BASE=debian:bookworm-slim
FROM ${BASE} AS libs
# Empty: dpkg --print-architecture of the base (what buildx runs for each platform).
ARG AUV_ARCH=
COPY dist/ /dist/
RUN set -eu; \
    arch="${AUV_ARCH:-$(dpkg --print-architecture)}"; \
    mkdir -p /rootfs/usr/bin /rootfs/tmp /rootfs/usr/blueos/extensions/auv; \
    cp "/dist/$arch/auv" /rootfs/usr/bin/auv; \
    if ldd /rootfs/usr/bin/auv | grep 'not found'; then exit 1; fi; \
    for lib in $(ldd /rootfs/usr/bin/auv | grep -o '/[^ ]*'); do \
        mkdir -p "/rootfs$(dirname "$lib")"; \
        cp -L "$lib" "/rootfs$lib"; \
    done; \
    chmod 1777 /rootfs/tmp; \
    /rootfs/usr/bin/auv --version

FROM scratch
COPY --from=libs /rootfs/ /

ARG VERSION=0.1.0
ARG REPO=auv-robotics/auv
# What BlueOS's Extensions Manager reads. permissions is the Docker ContainerCreate
# payload it passes, and no more than the stack needs:
# - NetworkMode host: BlueOS's MAVLink router endpoint on 127.0.0.1, the page's port
#   found by BlueOS's scan (8765: none of BlueOS's own), the bridge's Zenoh on 7448;
# - ShmSize 256 MiB: the services' iceoryx2 segments (about 70 MiB measured; Docker's
#   default /dev/shm is 64 MiB);
# - SYS_NICE and IPC_LOCK with the rtprio and memlock ulimits: SCHED_FIFO and mlockall
#   inside (without them it runs, and an armed run refuses to start: --rt strict);
# - the extension's folder: auv.env, keys, runs.
LABEL version="${VERSION}"
LABEL permissions='\
{\
  "ExposedPorts": {\
    "8765/tcp": {}\
  },\
  "HostConfig": {\
    "NetworkMode": "host",\
    "Binds": ["/usr/blueos/extensions/auv:/usr/blueos/extensions/auv"],\
    "ShmSize": 268435456,\
    "CapAdd": ["SYS_NICE", "IPC_LOCK"],\
    "Ulimits": [\
      {"Name": "rtprio", "Soft": 99, "Hard": 99},\
      {"Name": "memlock", "Soft": -1, "Hard": -1}\
    ]\
  }\
}'
LABEL authors='[{"name": "auv", "email": "auv@example.invalid"}]'
LABEL company='{"name": "auv", "about": "PID-FTSMC trajectory tracking for the BlueROV2", "email": "auv@example.invalid"}'
LABEL type="tool"
LABEL tags='["control", "navigation", "data-collection"]'
LABEL readme="https://raw.githubusercontent.com/${REPO}/{tag}/docs/src/deployment.md"
LABEL links='{"source": "https://github.com/${REPO}", "documentation": "https://github.com/${REPO}/blob/main/docs/src/deployment.md"}'
LABEL requirements="core >= 1.1"

ENV AUV_LOG=info
EXPOSE 8765
WORKDIR /usr/blueos/extensions/auv
ENTRYPOINT ["/usr/bin/auv", "blueos"]

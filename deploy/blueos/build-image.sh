#!/usr/bin/env bash
# Build the auv BlueOS extension image, tagged auv-blueos:test and auv-blueos:<version>.
#   deploy/blueos/build-image.sh [--base IMAGE] [--bin PATH] [--arch ARCH] [--repo OWNER/NAME]
# --bin: an auv binary already built (default: cargo build --release --bin auv);
# --arch: its dpkg architecture (default: this host's). The binary is stripped into
# target/blueos/context/dist/<arch>/auv, the build context.
set -euo pipefail
cd "$(dirname "$0")/../.."
base=debian:bookworm-slim
bin=
arch=
repo=auv-robotics/auv
while [ $# -gt 0 ]; do
    case "$1" in
        --base) base="$2"; shift 2 ;;
        --bin) bin="$2"; shift 2 ;;
        --arch) arch="$2"; shift 2 ;;
        --repo) repo="$2"; shift 2 ;;
        *) echo "build-image.sh: unknown argument $1 (--base IMAGE, --bin PATH, --arch ARCH, --repo OWNER/NAME)" >&2; exit 2 ;;
    esac
done
deploy/blueos/engine.sh
if [ -z "$bin" ]; then
    cargo build --release --bin auv
    bin=target/release/auv
fi
[ -n "$arch" ] || arch="$(dpkg --print-architecture 2>/dev/null || uname -m)"
version="$(sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -n1)"
ctx=target/blueos/context
rm -rf "$ctx"
mkdir -p "$ctx/dist/$arch"
"${STRIP:-strip}" -o "$ctx/dist/$arch/auv" "$bin" 2>/dev/null || cp "$bin" "$ctx/dist/$arch/auv"
if ! docker image inspect "$base" >/dev/null 2>&1 && ! docker pull -q "$base" >/dev/null 2>&1; then
    echo "missing: the base image $base (no registry reachable? make one: deploy/blueos/local-base.sh, then --base auv-base:local)" >&2
    exit 1
fi
docker build -q -f deploy/blueos/Dockerfile \
    --build-arg "BASE=$base" --build-arg "AUV_ARCH=$arch" \
    --build-arg "VERSION=$version" --build-arg "REPO=$repo" \
    -t auv-blueos:test -t "auv-blueos:$version" "$ctx" >/dev/null
echo "auv-blueos:$version ($(docker image inspect -f '{{.Size}}' auv-blueos:test) bytes)"

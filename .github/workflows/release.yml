# The release: the auv binary for the three architectures BlueOS runs on, a .deb each,
# and the BlueOS extension image for all three, pushed to Docker Hub.
#
# Untested where it was written (no GitHub runner, no registry, no arm machine there):
# tests/release.rs checks its shape, and the two scripts it calls are the ones the tests
# run (deploy/blueos/build-image.sh's Dockerfile, deploy/deb/build-deb.sh).
name: release

on:
  push:
    tags: ["v*"]
  workflow_dispatch:

permissions:
  contents: write

jobs:
  binaries:
    name: auv for ${{ matrix.arch }}
    runs-on: ubuntu-24.04
    strategy:
      fail-fast: false
      matrix:
        include:
          - target: x86_64-unknown-linux-gnu
            arch: amd64
            strip: strip
          - target: aarch64-unknown-linux-gnu
            arch: arm64
            strip: aarch64-linux-gnu-strip
          # 32-bit ARM (a Raspberry Pi on a 32-bit BlueOS): where iceoryx2 builds for it.
          - target: armv7-unknown-linux-gnueabihf
            arch: armhf
            strip: arm-linux-gnueabihf-strip
    steps:
      - uses: actions/checkout@v4
      # The toolchain these tests ran on (its branch per Rust release).
      - uses: dtolnay/rust-toolchain@1.95.0
        with:
          targets: ${{ matrix.target }}
      - name: cross (Docker images with each target's C toolchain and an old glibc)
        run: cargo install cross --locked --version 0.2.5
      - name: binutils for stripping foreign binaries
        run: sudo apt-get update && sudo apt-get install -y binutils-aarch64-linux-gnu binutils-arm-linux-gnueabihf
      - name: build
        run: cross build --release --bin auv --target ${{ matrix.target }}
      - name: the .deb
        env:
          STRIP: ${{ matrix.strip }}
        run: deploy/deb/build-deb.sh --bin target/${{ matrix.target }}/release/auv --arch ${{ matrix.arch }}
      - name: staged for the image
        run: |
          mkdir -p dist/${{ matrix.arch }}
          cp target/${{ matrix.target }}/release/auv dist/${{ matrix.arch }}/auv
      - uses: actions/upload-artifact@v4
        with:
          name: auv-${{ matrix.arch }}
          path: |
            dist/${{ matrix.arch }}/auv
            target/debian/*.deb

  image:
    name: the BlueOS extension image
    needs: binaries
    runs-on: ubuntu-24.04
    steps:
      - uses: actions/checkout@v4
      - uses: actions/download-artifact@v4
        with:
          pattern: auv-*
          path: artifacts
      - name: the build context (dist/<dpkg arch>/auv, as build-image.sh stages it)
        run: |
          for arch in amd64 arm64 armhf; do
            mkdir -p target/blueos/context/dist/$arch
            cp artifacts/auv-$arch/dist/$arch/auv target/blueos/context/dist/$arch/auv
            chmod 0755 target/blueos/context/dist/$arch/auv
          done
      - name: version
        id: version
        run: echo "version=$(sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -n1)" >> "$GITHUB_OUTPUT"
      - uses: docker/setup-qemu-action@v3
      - uses: docker/setup-buildx-action@v3
      - uses: docker/login-action@v3
        with:
          username: ${{ secrets.DOCKER_USERNAME }}
          password: ${{ secrets.DOCKER_PASSWORD }}
      - uses: docker/build-push-action@v6
        with:
          context: target/blueos/context
          file: deploy/blueos/Dockerfile
          platforms: linux/amd64,linux/arm64/v8,linux/arm/v7
          build-args: |
            BASE=debian:bookworm-slim
            VERSION=${{ steps.version.outputs.version }}
            REPO=${{ github.repository }}
          push: true
          tags: |
            ${{ secrets.DOCKER_USERNAME }}/blueos-auv:${{ steps.version.outputs.version }}
            ${{ secrets.DOCKER_USERNAME }}/blueos-auv:latest

  debs:
    name: the .debs on the release
    needs: binaries
    if: startsWith(github.ref, 'refs/tags/')
    runs-on: ubuntu-24.04
    steps:
      - uses: actions/download-artifact@v4
        with:
          pattern: auv-*
          path: artifacts
      - uses: softprops/action-gh-release@v2
        with:
          files: artifacts/*/target/debian/*.deb

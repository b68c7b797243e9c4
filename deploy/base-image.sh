#!/usr/bin/env bash
# Makes the Dockerfile's base image, debian:bookworm-slim, on a machine that cannot pull it:
# a minimal Debian root filesystem from debootstrap (from a Debian package mirror, no
# container registry), trimmed the way the official -slim image is (no docs, man pages or
# locales), then `docker import`ed under exactly the name the Dockerfile uses. A machine that
# can pull never needs this: `docker build` fetches the official image by the same name.
#
#   deploy/base-image.sh            # does nothing if the image is already there
#   deploy/base-image.sh --force    # rebuild it
#
# Needs root and debootstrap (installed with apt-get if missing). Env: NOMOPP_BASE_IMAGE
# (default debian:bookworm-slim), DEBIAN_MIRROR (default http://deb.debian.org/debian).
set -euo pipefail

image="${NOMOPP_BASE_IMAGE:-debian:bookworm-slim}"
suite="${image#*:}"
suite="${suite%-slim}"
mirror="${DEBIAN_MIRROR:-http://deb.debian.org/debian}"

if [[ "${1:-}" != "--force" ]] && docker image inspect "$image" >/dev/null 2>&1; then
    echo "base image $image is present: nothing to do"
    exit 0
fi
if [[ $(id -u) -ne 0 ]]; then
    echo "base-image.sh: debootstrap needs root" >&2
    exit 1
fi
if ! command -v debootstrap >/dev/null; then
    echo "== installing debootstrap"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq debootstrap >/dev/null
fi

root="$(mktemp -d /tmp/nomopp-rootfs.XXXXXX)"
trap 'rm -rf "$root"' EXIT
echo "== debootstrap --variant=minbase $suite from $mirror"
started=$(date +%s)
debootstrap --variant=minbase "$suite" "$root" "$mirror" >/tmp/nomopp-debootstrap.log 2>&1 || {
    tail -30 /tmp/nomopp-debootstrap.log >&2
    exit 1
}
# What the official -slim image leaves out (its dpkg path-exclude list), plus apt's caches.
rm -rf "$root"/usr/share/doc/* "$root"/usr/share/man/* "$root"/usr/share/info/* \
    "$root"/usr/share/locale/* "$root"/usr/share/lintian "$root"/usr/share/linda \
    "$root"/var/cache/apt/*.bin "$root"/var/cache/apt/archives/*.deb \
    "$root"/var/lib/apt/lists/* "$root"/var/log/*.log "$root"/var/log/apt/* "$root"/tmp/*
cat >"$root"/etc/dpkg/dpkg.cfg.d/docker-slim <<'EOF'
path-exclude /usr/share/doc/*
path-include /usr/share/doc/*/copyright
path-exclude /usr/share/man/*
path-exclude /usr/share/info/*
path-exclude /usr/share/locale/*
path-exclude /usr/share/lintian/*
EOF
echo "$mirror" | sed 's|^|# debootstrap mirror: |' >"$root"/etc/nomopp-base-image
tar --numeric-owner -C "$root" -c . | docker import \
    --change 'CMD ["bash"]' \
    --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
    -m "debootstrap --variant=minbase $suite, trimmed like -slim (deploy/base-image.sh)" \
    - "$image" >/dev/null
echo "== $image imported in $(( $(date +%s) - started )) s: $(docker image inspect -f '{{.Size}}' "$image" | awk '{printf "%.1f MB", $1/1e6}')"

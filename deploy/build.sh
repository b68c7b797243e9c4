#!/usr/bin/env bash
# Builds the nomopp runtime image from this checkout, without pulling anything when the base
# image is already present (deploy/base-image.sh makes it where no registry is reachable):
#   1. the base image debian:bookworm-slim: kept if present, else made by deploy/base-image.sh
#      (or pulled, with NOMOPP_PULL=1, on a machine that can);
#   2. cargo build of planner-service and sim-client (release by default);
#   3. strip them and stage them with scenarios/, deploy/scenarios/ and maps/ into a
#      temporary build context;
#   4. docker build -f deploy/Dockerfile, tagged ${NOMOPP_IMAGE:-nomopp:latest}.
#
#   deploy/build.sh                  # release build (about 8 min the first time on 2 cores)
#   deploy/build.sh --profile dev    # debug binaries (CI reuses what `cargo test` built)
#   deploy/build.sh --no-cargo       # stage binaries already built, do not run cargo
#
# Honours CARGO_TARGET_DIR. Prints the image size at the end.
set -euo pipefail
cd "$(dirname "$0")/.."

profile=release
run_cargo=1
while [[ $# -gt 0 ]]; do
    case "$1" in
        --profile) profile="${2:?--profile needs release or dev}"; shift 2 ;;
        --no-cargo) run_cargo=0; shift ;;
        -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
        *) echo "build.sh: unknown argument $1" >&2; exit 2 ;;
    esac
done
case "$profile" in
    release) out_dir=release ;;
    dev|debug) profile=dev; out_dir=debug ;;
    *) echo "build.sh: --profile must be release or dev, not $profile" >&2; exit 2 ;;
esac
image="${NOMOPP_IMAGE:-nomopp:latest}"
base="$(sed -n 's/^FROM[[:space:]]\+\([^[:space:]]\+\).*/\1/p' deploy/Dockerfile | head -1)"
target="${CARGO_TARGET_DIR:-target}"

# 1. Base image.
if ! docker image inspect "$base" >/dev/null 2>&1; then
    if [[ "${NOMOPP_PULL:-0}" == 1 ]]; then
        docker pull "$base"
    else
        NOMOPP_BASE_IMAGE="$base" deploy/base-image.sh
    fi
fi

# 2. Binaries.
if [[ $run_cargo == 1 ]]; then
    echo "== cargo build --profile $profile -p planner-service -p sim-client"
    cargo build --profile "$profile" -p planner-service -p sim-client --bins
fi

# 3. Build context.
ctx="$(mktemp -d /tmp/nomopp-image.XXXXXX)"
log="$(mktemp /tmp/nomopp-image-build.XXXXXX)"
trap 'rm -rf "$ctx" "$log"' EXIT
mkdir -p "$ctx/bin"
for b in planner-service sim-client; do
    src="$target/$out_dir/$b"
    [[ -x "$src" ]] || { echo "build.sh: $src is missing (build it, or drop --no-cargo)" >&2; exit 1; }
    strip -o "$ctx/bin/$b" "$src"
done
cp -r scenarios maps "$ctx/"
cp deploy/scenarios/*.json "$ctx/scenarios/"

# 4. Image. The classic builder uses the local base image as it is (BuildKit would ask a
#    registry for its metadata first).
echo "== docker build $image (base $base)"
DOCKER_BUILDKIT=0 docker build -q -f deploy/Dockerfile -t "$image" "$ctx" >"$log" 2>&1 || {
    cat "$log" >&2
    exit 1
}
size=$(docker image inspect -f '{{.Size}}' "$image")
base_size=$(docker image inspect -f '{{.Size}}' "$base")
echo "image $image: $(awk -v s="$size" 'BEGIN{printf "%.1f MB", s/1e6}') ($(awk -v s="$base_size" 'BEGIN{printf "%.1f MB", s/1e6}') base + $(du -sh "$ctx/bin" | cut -f1) stripped binaries)"

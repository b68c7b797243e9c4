# nomopp runtime image: planner-service (serve, router, health, plan) and sim-client.
#
# Runtime only: the binaries are built on the host and staged into the build context by
# deploy/build.sh (see docs/deploy.md), so this file never needs a Rust image. The base is
# the stock Debian slim image; where no registry can be reached, deploy/base-image.sh makes
# an image of the same name locally (debootstrap + docker import), and this file is the same.
#
# Build context layout (made by deploy/build.sh):
#   bin/planner-service  bin/sim-client  scenarios/*.json  maps/*
FROM debian:bookworm-slim

LABEL org.opencontainers.image.title="nomopp" \
      org.opencontainers.image.description="nomopp path-planning service and simulator on Eclipse Zenoh" \
      org.opencontainers.image.licenses="Apache-2.0"

# An unprivileged user, and /out (the simulator's reports) owned by it, so that a named
# volume mounted there starts out writable.
RUN useradd --system --uid 10001 --user-group --home-dir /var/lib/nomopp --create-home nomopp \
    && install -d -o nomopp -g nomopp /out

COPY bin/planner-service bin/sim-client /usr/local/bin/
COPY scenarios/ /usr/share/nomopp/scenarios/
COPY maps/ /usr/share/nomopp/maps/

USER nomopp
WORKDIR /var/lib/nomopp
ENV RUST_LOG=info,zenoh=warn
# planner-service's zenoh router listens on 7447; `planner-service view` serves its page on 8090 (compose).
EXPOSE 7447 8090
CMD ["planner-service", "--help"]

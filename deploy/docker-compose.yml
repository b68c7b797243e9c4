# nomopp on docker compose: a zenoh router, the planner service and the simulator.
# Build the image first: deploy/build.sh (docs/deploy.md). Then, from this folder:
#
#   docker compose up -d router planner     # the service: router on 127.0.0.1:7447
#   docker compose run --rm sim             # the fleet scenario, once (exit 0 on success)
#   docker compose up                       # all three; sim exits when its run is over
#   docker compose --profile shards up      # two planners sharded by map id, two simulators
#   docker compose --profile view up -d     # also the live view on http://127.0.0.1:8090/
#   docker compose -f docker-compose.yml -f docker-compose.secure.yml up   # TLS + auth + ACL
#   docker compose down -v
#
# (docker-compose, the v1 tool, takes the same arguments.) Every container talks to the
# router only, through the explicit endpoint tcp/router:7447 in zenoh/*.json5: containers
# have no multicast. Profiles and variables are listed in docs/deploy.md.

x-nomopp: &nomopp
  image: ${NOMOPP_IMAGE:-nomopp:latest}
  networks: [nomopp]
  volumes:
    - ./zenoh:/etc/nomopp/zenoh:ro
  stop_grace_period: 10s
  # A lookup of `router` that cannot be answered (this container cut off the network) fails
  # after 1 s instead of 5, so reconnecting after a partition heals is not held up by it.
  dns_opt: ["timeout:1", "attempts:1"]

services:
  # A plain zenoh router: planner-service in router mode (no zenohd build; docs/deploy.md).
  router:
    <<: *nomopp
    command: ["planner-service", "router", "-c", "/etc/nomopp/zenoh/router.json5"]
    ports:
      # Host clients (Python, the examples, your robots' software) connect here.
      - "127.0.0.1:${NOMOPP_ROUTER_PORT:-7447}:7447"
    restart: unless-stopped
    healthcheck:
      # Healthy once it accepts a zenoh session.
      test: ["CMD", "planner-service", "health", "--session-only", "-e", "tcp/127.0.0.1:7447", "--no-multicast-scouting", "--timeout-s", "2"]
      interval: 2s
      timeout: 5s
      retries: 15
      start_period: 1s

  planner:
    <<: *nomopp
    command: ["planner-service", "serve", "-c", "/etc/nomopp/zenoh/planner.json5"]
    environment:
      NOMOPP_INSTANCE: planner
      # Empty: every map. The `shards` profile sets it to `fleet` (shards.env).
      NOMOPP_MAPS: ${NOMOPP_PLANNER_MAPS:-}
      RUST_LOG: ${NOMOPP_PLANNER_LOG:-info,zenoh=warn}
    depends_on:
      router:
        condition: service_healthy
    # A crashed planner comes back by itself; it fetches every map from its publishers at
    # start-up, so nothing needs to be re-published.
    restart: unless-stopped
    healthcheck:
      # Healthy while its liveliness token {p}/alive/planner/planner is seen at the router.
      test: ["CMD", "planner-service", "health", "-c", "/etc/nomopp/zenoh/planner.json5", "--instance", "planner", "--timeout-s", "2"]
      interval: 2s
      timeout: 5s
      retries: 15
      start_period: 1s

  # The simulator: the built-in fleet scenario (ten robots) at wall-clock speed, its report
  # in the `reports` volume. Exits 0 when every robot reached its goal without a collision.
  sim:
    <<: *nomopp
    command:
      - sim-client
      - run
      - --scenario
      - ${NOMOPP_SCENARIO:-fleet}
      - -c
      - /etc/nomopp/zenoh/sim.json5
      - --speedup
      - "${NOMOPP_SIM_SPEEDUP:-1}"
      - --runs
      - "${NOMOPP_SIM_RUNS:-1}"
      - --seed
      - "${NOMOPP_SIM_SEED:-1}"
      - --report
      - /out/${NOMOPP_REPORT:-fleet}.json
      - --no-progress
    volumes:
      - ./zenoh:/etc/nomopp/zenoh:ro
      - reports:/out
    depends_on:
      router:
        condition: service_healthy
    restart: "no"

  # --- profile `view`: the live view of the fleet (docs/view.md), a web page published on the
  # host's loopback only: http://127.0.0.1:${NOMOPP_VIEW_PORT:-8090}/
  #   docker compose --profile view up -d      (or `docker compose up -d view` beside the others)
  view:
    <<: *nomopp
    profiles: [view]
    command: ["planner-service", "view", "-c", "/etc/nomopp/zenoh/view.json5", "--http", "0.0.0.0:8090"]
    ports:
      - "127.0.0.1:${NOMOPP_VIEW_PORT:-8090}:8090"
    depends_on:
      router:
        condition: service_healthy
    restart: unless-stopped
    healthcheck:
      # Healthy once its zenoh session to the router opens (the image has no HTTP client).
      test: ["CMD", "planner-service", "health", "--session-only", "-c", "/etc/nomopp/zenoh/view.json5", "--timeout-s", "2"]
      interval: 5s
      timeout: 5s
      retries: 10
      start_period: 1s

  # --- profile `shards`: two planners sharded by map id, and a second simulator.
  #   docker compose --env-file shards.env up
  # shards.env turns the profile on and restricts `planner` to map `fleet`
  # (NOMOPP_PLANNER_MAPS); planner-b serves only `warehouse-short`, which sim-b drives.
  planner-b:
    <<: *nomopp
    profiles: [shards]
    command: ["planner-service", "serve", "-c", "/etc/nomopp/zenoh/planner.json5", "--maps", "${NOMOPP_PLANNER_B_MAPS:-warehouse-short}"]
    environment:
      NOMOPP_INSTANCE: planner-b
    depends_on:
      router:
        condition: service_healthy
    restart: unless-stopped
    healthcheck:
      test: ["CMD", "planner-service", "health", "-c", "/etc/nomopp/zenoh/planner.json5", "--instance", "planner-b", "--timeout-s", "2"]
      interval: 2s
      timeout: 5s
      retries: 15
      start_period: 1s

  sim-b:
    <<: *nomopp
    profiles: [shards]
    command:
      - sim-client
      - run
      - --scenario
      - ${NOMOPP_SCENARIO_B:-/usr/share/nomopp/scenarios/warehouse-short.json}
      - -c
      - /etc/nomopp/zenoh/sim.json5
      - --speedup
      - "${NOMOPP_SIM_SPEEDUP:-1}"
      - --report
      - /out/${NOMOPP_REPORT_B:-shard-b}.json
      - --no-progress
    volumes:
      - ./zenoh:/etc/nomopp/zenoh:ro
      - reports:/out
    depends_on:
      router:
        condition: service_healthy
    restart: "no"

networks:
  nomopp: {}

volumes:
  reports: {}

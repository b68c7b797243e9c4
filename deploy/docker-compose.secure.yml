# The secured variant: zenoh over TLS only, user/password authentication, and an access
# control list at the router (zenoh/secure/router.json5): only the simulator may put maps,
# obstacles and robot states; only the planner may publish Replans, answer plan queries and
# declare the planner liveliness token. Laid over docker-compose.yml:
#
#   deploy/gen-secrets.sh                       # certificates, passwords, configs in deploy/secrets
#   docker compose -f docker-compose.yml -f docker-compose.secure.yml up
#
# NOMOPP_SECRETS names another secrets folder (deploy/fault-test.sh uses a temporary one).
# It replaces each service's config with its generated one from /secrets (a compose profile
# can only add services, not change existing ones, so this variant is an override file).

x-secrets: &secrets
  - ${NOMOPP_SECRETS:-./secrets}:/secrets:ro

services:
  router:
    command: ["planner-service", "router", "-c", "/secrets/router.json5"]
    volumes: *secrets
    healthcheck:
      # As the read-only `monitor` user: healthy once TLS and authentication let it in.
      test: ["CMD", "planner-service", "health", "--session-only", "-c", "/secrets/monitor.json5", "--timeout-s", "2"]

  planner:
    command: ["planner-service", "serve", "-c", "/secrets/planner.json5"]
    volumes: *secrets
    healthcheck:
      test: ["CMD", "planner-service", "health", "-c", "/secrets/planner.json5", "--instance", "planner", "--timeout-s", "2"]

  sim:
    command:
      - sim-client
      - run
      - --scenario
      - ${NOMOPP_SCENARIO:-fleet}
      - -c
      - /secrets/sim.json5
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
      - ${NOMOPP_SECRETS:-./secrets}:/secrets:ro
      - reports:/out

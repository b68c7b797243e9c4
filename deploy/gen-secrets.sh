#!/usr/bin/env bash
# Makes everything the secured variant (docker-compose.secure.yml) needs, in one folder that
# compose mounts read-only at /secrets:
#   ca.pem                      a throwaway certificate authority (its key is deleted after use)
#   router.pem, router-key.pem  the router's TLS certificate (DNS:router, DNS:localhost, IP:127.0.0.1)
#   users.txt                   the router's user:password dictionary (sim, planner, monitor)
#   router.json5                copied from deploy/zenoh/secure/
#   sim.json5, planner.json5, monitor.json5   client configs with their user's password
#
#   deploy/gen-secrets.sh [DIR]     # default deploy/secrets (git-ignored)
#
# Test and demo material: fresh random passwords and keys each run, valid 7 days. For a real
# deployment, bring your own CA and passwords, chown the folder to the image's user (uid
# 10001) and make the keys 0600.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
dir="${1:-$here/secrets}"
mkdir -p "$dir"
cd "$dir"
command -v openssl >/dev/null || { echo "gen-secrets.sh: openssl is needed" >&2; exit 1; }

openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days 7 \
    -subj "/CN=nomopp test CA" -keyout ca-key.pem -out ca.pem \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" 2>/dev/null
openssl req -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -subj "/CN=router" \
    -keyout router-key.pem -out router.csr 2>/dev/null
printf '%s\n' "subjectAltName=DNS:router,DNS:localhost,IP:127.0.0.1" "basicConstraints=CA:FALSE" \
    "keyUsage=critical,digitalSignature" "extendedKeyUsage=serverAuth" >router.ext
openssl x509 -req -in router.csr -CA ca.pem -CAkey ca-key.pem -CAcreateserial -days 7 \
    -extfile router.ext -out router.pem 2>/dev/null
rm -f ca-key.pem ca.srl router.csr router.ext

: >users.txt
for user in sim planner monitor; do
    pw="$(openssl rand -hex 16)"
    echo "$user:$pw" >>users.txt
    sed -e "s|@USER@|$user|g" -e "s|@PASSWORD@|$pw|g" -e "s|@ENDPOINT@|tls/router:7447|g" -e "s|@SECRETS@|/secrets|g" \
        "$here/zenoh/secure/client.json5.in" >"$user.json5"
done
# The monitor is the router's own healthcheck: it connects to the router from inside it.
sed -i "s|tls/router:7447|tls/localhost:7447|" monitor.json5
cp "$here/zenoh/secure/router.json5" router.json5
# The containers run as an unprivileged user: let it read this throwaway material.
chmod 0755 .
chmod 0644 ./*
echo "secrets written to $dir"

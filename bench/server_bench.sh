#!/usr/bin/env bash
# GET /api/v1/state throughput with wrk on loopback while robotd runs its simulated default
# (issue 6, "Performance": target >= 5,000 requests/s).
# Usage: bench/server_bench.sh [ROBOTD_BINARY]   (default build/server/daemon/robotd)
# Starts robotd on a free loopback port with a known token, waits for /api/v1/health, runs
# `wrk -t2 -c50 -d20s http://127.0.0.1:PORT/api/v1/state`, prints wrk's summary, stops robotd.
# Needs wrk (scripts/setup installs it) and curl.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
robotd=${1:-$here/build/server/daemon/robotd}
token=bench-token
command -v wrk >/dev/null || { echo "server_bench: wrk not found (run scripts/setup)" >&2; exit 1; }
[[ -x $robotd ]] || { echo "server_bench: $robotd not built" >&2; exit 1; }

# A free port: a random one in 20000-29999 that nothing answers on.
port=
for _ in $(seq 1 50); do
  p=$((20000 + RANDOM % 10000))
  if ! (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null; then port=$p; break; fi
done
[[ -n $port ]] || { echo "server_bench: no free port found" >&2; exit 1; }
log=$(mktemp /tmp/server_bench.XXXXXX.log)
"$robotd" --listen "127.0.0.1:$port" --token "$token" >"$log" 2>&1 &
pid=$!
trap 'kill $pid 2>/dev/null || true; wait $pid 2>/dev/null || true' EXIT

for _ in $(seq 1 100); do
  curl -sf "http://127.0.0.1:$port/api/v1/health" >/dev/null && break
  kill -0 $pid 2>/dev/null || { echo "server_bench: robotd exited; log:" >&2; cat "$log" >&2; exit 1; }
  sleep 0.1
done
curl -sf "http://127.0.0.1:$port/api/v1/health" >/dev/null || { echo "server_bench: no health" >&2; exit 1; }
echo "server_bench: robotd pid $pid on 127.0.0.1:$port (log $log)"
wrk -t2 -c50 -d20s "http://127.0.0.1:$port/api/v1/state"

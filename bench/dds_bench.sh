#!/bin/bash
# DDS bridge benchmark (issue 8; figures in bench/RESULTS.md, "DDS bridge (issue 8)").
#   bench/dds_bench.sh [BUILD_DIR] [latency|fleet|all]
# latency: dds_bench pub (a Bridge over a StateBus, fresh states at 30 Hz) and dds_bench sub in
#          separate processes on the loopback configuration, 30 s after a 2 s warm-up.
# fleet:   three robotd (simulation; namespaces fleet1..3, one DDS domain, HTTP on free ports) and
#          one dds_bench sub seeing all three for 60 s: counts, state.seq gaps, latency.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$here/build}"
what="${2:-all}"
domain="${DDS_BENCH_DOMAIN:-77}"
export CYCLONEDDS_URI="file://$here/server/dds/cyclonedds-loopback.xml"
tmp="$(mktemp -d)"
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; rm -rf "$tmp"; }
trap cleanup EXIT

echo "# $(date -u +%Y-%m-%dT%H:%M:%SZ) $(nproc) cores, load average: $(cut -d' ' -f1-3 /proc/loadavg)"
if [[ "$what" == latency || "$what" == all ]]; then
  "$build/bench/dds_bench" pub --robot-name benchlat --dds-domain "$domain" --rate-hz 30 --seconds 36 > "$tmp/pub.json" &
  pids+=($!)
  sleep 1
  "$build/bench/dds_bench" sub --robots benchlat --dds-domain "$domain" --seconds 30 --warmup-seconds 2
  wait "${pids[-1]}" || true
  cat "$tmp/pub.json"
  echo "# after latency: load average: $(cut -d' ' -f1-3 /proc/loadavg)"
fi
if [[ "$what" == fleet || "$what" == all ]]; then
  cfg="$tmp/robotd.json"
  printf '{"api": {"listen": "127.0.0.1:0", "token": "bench", "token_file": ""}, "dds": {"domain_id": %d}, "logging": {"level": "warn"}}\n' "$domain" > "$cfg"
  for i in 1 2 3; do
    "$build/server/daemon/robotd" --config "$cfg" --robot-name "fleet$i" > "$tmp/robotd$i.out" 2> "$tmp/robotd$i.err" &
    pids+=($!)
  done
  for i in 1 2 3; do
    for _ in $(seq 100); do grep -q dashboard "$tmp/robotd$i.out" && break; sleep 0.2; done
    grep -o 'http://[^ #]*' "$tmp/robotd$i.out" | head -1 | sed "s/^/# robotd fleet$i: /"
  done
  "$build/bench/dds_bench" sub --robots fleet1,fleet2,fleet3 --dds-domain "$domain" --seconds 60 --warmup-seconds 3
  for i in 1 2 3; do  # the publishers' side: states published, versions skipped, write errors
    url="$(grep -o 'http://[^ #]*' "$tmp/robotd$i.out" | head -1)"
    curl -s "${url}api/v1/metrics" | grep -E '^robotd_dds_(published_total\{topic="state"|state_versions_skipped|write_errors)' | sed "s/^/# fleet$i /"
  done
  echo "# after fleet: load average: $(cut -d' ' -f1-3 /proc/loadavg)"
fi

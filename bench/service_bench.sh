#!/usr/bin/env bash
# The service's throughput and latency beside the in-process figures (bench/RESULTS.md, "Service
# throughput"): one rapidplan-server (--threads 2) on a free loopback port, and the load-test client
# on the same machine, for
#   1. RAPPIDS 640x480 at a 10 ms budget, closed loop, concurrency 1 and 2 (in-process figure:
#      rapidplan-bench-paper --experiment rappids-budget);
#   2. random-sphere batch labelling through Check, 1000 trajectories a call, concurrency 1 and 2
#      (in-process figure: rapidplan-bench-micro BM_RandomSphereCheck), and the same candidates
#      through Label (packed rows and columns), 1000 and 10000 a call (bench/label_bench.py has
#      the streamed file, Python and the server's RSS);
#   3. stopping-prisms Plan (100 candidates), concurrency 2 (the request overhead at its smallest),
#      and the same problems as PlanBatch calls of 32 (--rpc batch), concurrency 2.
# Each run writes its JSON report to bench/results/service-<name>.json and prints the summary line.
# Usage: bench/service_bench.sh [SECONDS per run, default 10]. Needs a build (scripts/build).
# Run it on a quiet machine: client and server share the cores.
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_PER_RUN="${1:-10}"
BUILD_DIR="${RAPIDPLAN_BUILD_DIR:-build}"
OUT_DIR=bench/results
mkdir -p "$OUT_DIR"
server_out=$(mktemp) server_log=$(mktemp)
"$BUILD_DIR/server/rapidplan-server" --listen 127.0.0.1:0 --threads 2 >"$server_out" 2>"$server_log" &
server_pid=$!
trap 'kill -TERM $server_pid 2>/dev/null || true; wait $server_pid 2>/dev/null || true; rm -f "$server_out" "$server_log"' EXIT
for _ in $(seq 100); do
  grep -q "listening on" "$server_out" 2>/dev/null && break
  kill -0 "$server_pid" 2>/dev/null || { cat "$server_log" >&2; exit 1; }
  sleep 0.1
done
addr=$(sed -n 's/^listening on //p' "$server_out" | head -1)
[ -n "$addr" ] || { echo "service_bench: the server did not start" >&2; exit 1; }
echo "service_bench: rapidplan-server on $addr; $(lscpu | sed -n 's/^Model name: *//p'), $(nproc) CPUs" >&2

run() {
  local name="$1"; shift
  "$BUILD_DIR/client/rapidplan-client" loadtest --target "$addr" --duration "$SECONDS_PER_RUN" \
    --warmup 1 --seed 1 --quiet --report-json "$OUT_DIR/service-$name.json" "$@" >/dev/null
  jq -r --arg name "$name" '[$name, "rps", (.rps|floor), "p50_ms", .latency_ms.p50, "p99_ms",
      .latency_ms.p99, "candidates_mean", (.planner.mean_candidates|floor), "candidates_p50",
      .planner.candidates_p50, "found", .planner.found_fraction, "plan_ms", .planner.mean_plan_ms,
      "labelled_per_s", ((.check.trajectories_per_s // .label.trajectories_per_second // 0)|floor),
      "fast_us", (.check.mean_fast_us // .label.mean_fast_us // 0),
      "server_beyond_us", (.label.server_beyond_fast_and_feasibility_us // 0), "problems_per_s", ((.batch.problems_per_s // .rps)|floor)]
      | map(tostring) | join(" ")' "$OUT_DIR/service-$name.json"
}

run rappids-640x480-10ms-c1 --scenario rappids-640x480 --budget-ms 10 --candidates 0 --concurrency 1
run rappids-640x480-10ms-c2 --scenario rappids-640x480 --budget-ms 10 --candidates 0 --concurrency 2
run random-sphere-check-c1 --scenario random-sphere --rpc check --trajectories-per-call 1000 --concurrency 1
run random-sphere-check-c2 --scenario random-sphere --rpc check --trajectories-per-call 1000 --concurrency 2
run random-sphere-label-c1 --scenario random-sphere --rpc label --trajectories-per-call 1000 --concurrency 1
run random-sphere-label-c2 --scenario random-sphere --rpc label --trajectories-per-call 1000 --concurrency 2
run random-sphere-check10k-c1 --scenario random-sphere --rpc check --trajectories-per-call 10000 --concurrency 1
run random-sphere-label10k-c1 --scenario random-sphere --rpc label --trajectories-per-call 10000 --concurrency 1
run stopping-prisms-c2 --scenario stopping-prisms --concurrency 2
run stopping-prisms-batch32-c2 --scenario stopping-prisms --rpc batch --problems-per-call 32 --concurrency 2

#!/usr/bin/env python3
"""Parses a Prometheus text exposition (format 0.0.4) from stdin with the reference Python
client's parser and checks the families rapidplan-server exports. Exit 0 when it parses and the
counts match the arguments: PLAN_OK PLAN_INVALID CANDIDATES."""
import sys

from prometheus_client.parser import text_string_to_metric_families


def main():
    plan_ok, plan_invalid, candidates = (float(a) for a in sys.argv[1:4])
    families = {f.name: f for f in text_string_to_metric_families(sys.stdin.read())}
    expected_types = {
        "rapidplan_calls": "counter",
        "rapidplan_call_latency_seconds": "histogram",
        "rapidplan_candidates_evaluated": "counter",
        "rapidplan_stream_frames_dropped": "counter",
        "rapidplan_queued_calls": "gauge",
        "rapidplan_running_calls": "gauge",
        "rapidplan_uptime_seconds": "gauge",
    }
    for name, kind in expected_types.items():
        if name not in families or families[name].type != kind:
            sys.exit(f"family {name} missing or not a {kind}: {sorted(families)}")
    calls = {(s.labels["method"], s.labels["code"]): s.value
             for s in families["rapidplan_calls"].samples}
    if calls.get(("Plan", "OK")) != plan_ok or calls.get(("Plan", "INVALID_ARGUMENT")) != plan_invalid:
        sys.exit(f"calls {calls}")
    if families["rapidplan_candidates_evaluated"].samples[0].value != candidates:
        sys.exit("candidates")
    count = [s.value for s in families["rapidplan_call_latency_seconds"].samples
             if s.name.endswith("_count") and s.labels["method"] == "Plan"]
    if count != [plan_ok + plan_invalid]:
        sys.exit(f"histogram count {count}")


if __name__ == "__main__":
    main()

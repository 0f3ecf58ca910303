#!/usr/bin/python3
"""Columnar labelling against Check, through the service on the local machine (bench/RESULTS.md,
"Label service"). Starts rapidplan-server (--threads 2) on a free loopback port and measures,
in one sitting:

  1. loadtest --rpc check and --rpc label (trajectory rows, and end states the server generates
     from), random-sphere, K trajectories a call, concurrency 1, 2 and 3, alternated (the same
     candidates: the client draws them the same way for all three);
  2. a file of N random-sphere trajectories (.npy, one scene: one problem's start state and
     sphere, candidates drawn as the scenario draws them) labelled by `rapidplan-client check`
     through LabelStream (fast checker and feasibility), the server's RSS sampled every 0.2 s;
     then the first 10^6 with the ground truth on;
  3. the Python package's label() on the first 10^6 rows from numpy, against the C++ client on
     the same rows (labels compared);
  4. a streamed job cancelled by its deadline after 1 s: how long until the server has ended it
     (GetStats counts the LabelStream call).

Usage: bench/label_bench.py [--rows N] [--seconds S] [--per-call K]. Needs a build
(scripts/build) and the Debian packages of scripts/install-deps. Writes
bench/results/label-bench.json; run on a quiet machine: client and server share the cores."""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUILD = os.environ.get("RAPIDPLAN_BUILD_DIR", os.path.join(ROOT, "build"))
sys.path.insert(0, os.path.join(ROOT, "python", "build_backend"))
import rapidplan_build  # noqa: E402

_package = tempfile.mkdtemp(prefix="rapidplan-bench-")
rapidplan_build.build_tree(_package)
sys.path.insert(0, _package)
import numpy as np  # noqa: E402
import rapidplan  # noqa: E402
from rapidplan.v1 import planner_pb2 as pb  # noqa: E402

CLIENT = os.path.join(BUILD, "client", "rapidplan-client")
SERVER = os.path.join(BUILD, "server", "rapidplan-server")


def start_server():
    process = subprocess.Popen([SERVER, "--listen", "127.0.0.1:0", "--threads", "2"],
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    for line in process.stdout:
        if line.startswith("listening on "):
            return process, line.split()[-1]
    raise RuntimeError("the server did not start")


def rss_mb(pid):
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return 0.0


class RssSampler:
    def __init__(self, pid, period=0.2):
        self.pid, self.period, self.samples, self._stop = pid, period, [], threading.Event()
        self._thread = threading.Thread(target=self._run)

    def _run(self):
        while not self._stop.wait(self.period):
            self.samples.append((time.monotonic(), rss_mb(self.pid)))

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()


def cpu_s(pid):
    """User + system CPU seconds of a process so far."""
    with open("/proc/%d/stat" % pid) as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def loadtest(address, rpc, per_call, concurrency, seconds, out_dir, label_rows="trajectories"):
    name = rpc if rpc == "check" else "label-" + label_rows
    report = os.path.join(out_dir, "label-bench-loadtest-%s-c%d.json" % (name, concurrency))
    subprocess.run([CLIENT, "loadtest", "--target", address, "--scenario", "random-sphere",
                    "--rpc", rpc, "--label-rows", label_rows, "--trajectories-per-call",
                    str(per_call), "--concurrency", str(concurrency), "--duration", str(seconds),
                    "--warmup", "1", "--seed", "1", "--quiet", "--report-json", report],
                   check=True, stdout=subprocess.DEVNULL)
    with open(report) as f:
        r = json.load(f)
    return r["check" if rpc == "check" else "label"]


def random_sphere_file(n, path, scene_path):
    """One random-sphere problem (start at rest at 0 with a drawn velocity and acceleration, one
    sphere) and n candidates drawn as the scenario's sampler draws them (end position, velocity,
    acceleration in [-4, 4]^3, duration in [0.2, 4] s)."""
    rng = np.random.default_rng(1)
    v0, a0 = rng.uniform(-4, 4, 3), rng.uniform(-4, 4, 3)
    center, radius = rng.uniform(-4, 4, 3), rng.uniform(0.1, 1.5)
    rows = np.lib.format.open_memmap(path, mode="w+", dtype="<f8", shape=(n, rapidplan.COLUMNS))
    block = 1 << 20
    for start in range(0, n, block):
        m = min(block, n - start)
        rows[start:start + m] = rapidplan.min_jerk(
            np.zeros(3), v0, a0, rng.uniform(-4, 4, (m, 3)), rng.uniform(-4, 4, (m, 3)),
            rng.uniform(-4, 4, (m, 3)), rng.uniform(0.2, 4.0, m))
    rows.flush()
    del rows
    with open(scene_path, "w") as f:
        json.dump({"obstacles": [{"id": "ball", "sphere": {"center": list(center),
                                                           "radius": float(radius)}}]}, f)
    return rapidplan.convex_scene([rapidplan.sphere(center, radius)])


def cpp_check(address, scene_path, rows_path, extra=()):
    run = subprocess.run([CLIENT, "check", "--target", address, "--scene", scene_path,
                          "--trajectories", rows_path, "--json", "--progress", "off"] + list(extra),
                         check=False, capture_output=True, text=True)
    if run.returncode not in (0, 1):
        raise RuntimeError(run.stderr)
    return json.loads(run.stdout)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--rows", type=int, default=10_000_000)
    parser.add_argument("--seconds", type=float, default=5)
    parser.add_argument("--per-call", type=int, default=10000)
    args = parser.parse_args()
    out_dir = os.path.join(ROOT, "bench", "results")
    os.makedirs(out_dir, exist_ok=True)
    work = tempfile.mkdtemp(prefix="rapidplan-label-bench-")
    server, address = start_server()
    results = {"rows": args.rows, "per_call": args.per_call,
               "machine": subprocess.run(["sh", "-c", "lscpu | sed -n 's/^Model name: *//p'"],
                                         capture_output=True, text=True).stdout.strip(),
                               "cpus": os.cpu_count(), "date": time.strftime("%Y-%m-%d %H:%M UTC",
                                                                            time.gmtime())}
    try:
        # 1. Check against Label, alternated.
        results["loadtest"] = []
        variants = [("check", "trajectories"), ("label", "trajectories"), ("label", "end-states")]
        for concurrency in (1, 2, 3):
            for rpc, label_rows in variants * 2:
                cpu0 = cpu_s(server.pid)
                r = loadtest(address, rpc, args.per_call, concurrency, args.seconds, out_dir,
                             label_rows)
                row = {"rpc": rpc, "concurrency": concurrency,
                       "trajectories_per_s": r.get("trajectories_per_s",
                                                   r.get("trajectories_per_second")),
                       # The server process's CPU over warmup and run, per counted trajectory:
                       # an upper bound on its own cost (the warmup's calls are in the numerator).
                       "server_cpu_us_bound": (cpu_s(server.pid) - cpu0) * 1e6
                       / max(1, r["trajectories"])}
                if rpc == "label":
                    row["label_rows"] = label_rows
                for key in ("server_decode_us", "server_check_us", "server_feasibility_us",
                            "server_encode_us", "server_beyond_fast_and_feasibility_us",
                            "mean_fast_us"):
                    if key in r:
                        row[key] = r[key]
                results["loadtest"].append(row)
                print("loadtest", json.dumps(row), flush=True)

        # 2. The file, streamed, with the server's RSS.
        rows_path, scene_path = os.path.join(work, "rows.npy"), os.path.join(work, "scene.json")
        scene = random_sphere_file(args.rows, rows_path, scene_path)
        cpp_check(address, scene_path, rows_path)  # warm the page cache and the server
        rss_before = rss_mb(server.pid)
        with RssSampler(server.pid) as sampler:
            streamed = cpp_check(address, scene_path, rows_path)
        rss = [mb for _, mb in sampler.samples]
        results["stream"] = {"summary": streamed, "rss_mb_before": rss_before,
                             "rss_mb_min": min(rss) if rss else None,
                             "rss_mb_max": max(rss) if rss else None, "rss_samples": len(rss)}
        print("stream", json.dumps(results["stream"]), flush=True)

        first = np.load(rows_path, mmap_mode="r")[: min(args.rows, 1_000_000)]
        million_path = os.path.join(work, "million.npy")
        np.save(million_path, np.ascontiguousarray(first))
        truth = cpp_check(address, scene_path, million_path, ["--ground-truth"])
        results["stream_ground_truth"] = truth
        print("stream_ground_truth", json.dumps(truth), flush=True)

        # 3. Python against the C++ client, the same 10^6 rows.
        rows = np.load(million_path)
        client = rapidplan.Client(address, timeout=600)
        limits = rapidplan.limits()
        timings = {"python_s": [], "cpp_s": []}
        for _ in range(3):
            start = time.perf_counter()
            labels = client.label(rows, scene, limits)
            timings["python_s"].append(time.perf_counter() - start)
            cpp = cpp_check(address, scene_path, million_path,
                            ["--output", os.path.join(work, "labels.npy")])
            timings["cpp_s"].append(cpp["seconds"])
        written = np.load(os.path.join(work, "labels.npy"))
        results["python"] = dict(timings, rows=len(rows),
                                 labels_identical=bool(labels.tobytes() == written.tobytes()),
                                 free_fraction=float((labels["fast"] == rapidplan.FREE).mean()))
        print("python", json.dumps(results["python"]), flush=True)

        # 4. A stream ended by its deadline.
        big = np.load(rows_path, mmap_mode="r")
        stats0 = client.stub.GetStats(pb.GetStatsRequest()).calls_by_method_and_code
        before = sum(v for k, v in stats0.items() if k.startswith("LabelStream/"))
        short = rapidplan.Client(address, timeout=1.0)
        start = time.perf_counter()
        try:
            short.label(big, scene, limits)
            code = "OK"
        except rapidplan.RapidplanError as e:
            code = e.code.name
        client_s = time.perf_counter() - start
        while True:
            stats = client.stub.GetStats(pb.GetStatsRequest()).calls_by_method_and_code
            if sum(v for k, v in stats.items() if k.startswith("LabelStream/")) > before:
                break
            time.sleep(0.001)
        results["deadline"] = {"client_code": code, "client_s": client_s,
                               "server_ended_s": time.perf_counter() - start,
                               "server_codes": {k: v for k, v in stats.items()
                                                if k.startswith("LabelStream/")}}
        print("deadline", json.dumps(results["deadline"]), flush=True)
    finally:
        server.terminate()
        server.wait()
    with open(os.path.join(out_dir, "label-bench.json"), "w") as f:
        json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()

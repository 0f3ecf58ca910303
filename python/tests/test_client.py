"""The rapidplan package against real servers on loopback: label() gives Check's labels (convex
and depth scenes, one call and streamed, one server and two; end states against Check's
generated items), bad input raises with the server's message naming the chunk and row, plan()
and evaluate()."""

import math

import numpy as np
import pytest

import rapidplan
from rapidplan.v1 import planner_pb2 as pb

LIMITS = rapidplan.limits(radius=0.2)


def forest(seed=1, trees=30):
    rng = np.random.default_rng(seed)
    return rapidplan.convex_scene(
        [rapidplan.cylinder((x, y, -2), (0, 0, 1), 0.3, 6) for x, y in rng.uniform(-8, 8, (trees, 2))]
        + [rapidplan.sphere(c, 0.5) for c in rng.uniform(-6, 6, (10, 3))],
        bounds=((0, 0, 0), (10, 10, 4)))


def random_rows(n, seed=2, spread=3.0):
    rng = np.random.default_rng(seed)
    rows = np.zeros((n, rapidplan.COLUMNS))
    rows[:, 0:3] = rng.uniform(-8, 8, (n, 3)) * [1, 1, 0.3]
    rows[:, 3:6] = rng.uniform(-2, 2, (n, 3))
    rows[:, 9:18] = rng.uniform(-spread, spread, (n, 9))
    rows[:, 18] = rng.uniform(0.5, 2.0, n)
    return rows


def check(client, rows, scene, ground_truth, state_frame=pb.FRAME_UNSPECIFIED):
    """Check (the per-item RPC) on the same rows, as LABEL_DTYPE records."""
    request = pb.CheckRequest(limits=LIMITS, ground_truth=ground_truth, state_frame=state_frame)
    if isinstance(scene, pb.ConvexScene):
        request.convex.CopyFrom(scene)
    else:
        request.depth.CopyFrom(scene)
    frame = pb.FRAME_WORLD if isinstance(scene, pb.ConvexScene) else pb.FRAME_CAMERA
    for r in rows:
        t = request.items.add().explicit
        for field, k in (("position", 0), ("velocity", 3), ("acceleration", 6)):
            getattr(t.initial, field).CopyFrom(pb.Vec3(x=r[k], y=r[k + 1], z=r[k + 2]))
        for field, k in (("alpha", 9), ("beta", 12), ("gamma", 15)):
            getattr(t, field).CopyFrom(pb.Vec3(x=r[k], y=r[k + 1], z=r[k + 2]))
        t.duration = r[18]
        t.frame = frame
    response = client.stub.Check(request, timeout=60)
    out = np.empty(len(rows), dtype=rapidplan.LABEL_DTYPE)
    out["feasibility"] = [x.feasibility for x in response.results]
    out["fast"] = [x.fast for x in response.results]
    out["bounds"] = [x.bounds for x in response.results]
    out["ground_truth"] = [x.ground_truth for x in response.results]
    out["clearance"] = [x.clearance if ground_truth else math.nan for x in response.results]
    return out


def assert_same_labels(labels, expected, ground_truth):
    for field in ("feasibility", "fast", "bounds", "ground_truth"):
        np.testing.assert_array_equal(labels[field], expected[field], err_msg=field)
    if ground_truth:
        # Bit for bit: the same kernel's doubles.
        np.testing.assert_array_equal(labels["clearance"].view(np.uint64),
                                      expected["clearance"].view(np.uint64))


@pytest.mark.parametrize("ground_truth", [False, True])
def test_label_equals_check(server, ground_truth):
    scene = forest()
    rows = random_rows(600 if ground_truth else 4000)
    with rapidplan.Client(server.address, timeout=60) as client:
        expected = check(client, rows, scene, ground_truth)
        one_call = client.label(rows, scene, LIMITS, ground_truth=ground_truth)
        streamed = client.label(rows, scene, LIMITS, ground_truth=ground_truth, chunk_rows=250)
    assert len(one_call) == len(rows)
    assert_same_labels(one_call, expected, ground_truth)
    assert_same_labels(streamed, expected, ground_truth)
    fast = one_call["fast"]
    assert (fast == rapidplan.FREE).any() and (fast == rapidplan.COLLIDES).any()
    assert (one_call["bounds"] == rapidplan.COLLIDES).any()  # some leave the room
    if ground_truth:
        collides = one_call["ground_truth"] == rapidplan.COLLIDES
        assert collides.any()
        assert np.isfinite(one_call["first_contact_time"][collides]).all()
        assert np.isnan(one_call["first_contact_time"][~collides]).all()
        # The fast checker is conservative: no FREE the ground truth contradicts.
        assert not ((fast == rapidplan.FREE) & collides & (one_call["query_limit_reached"] == 0)).any()
    else:
        assert (one_call["ground_truth"] == rapidplan.NOT_CHECKED).all()
        assert np.isnan(one_call["clearance"]).all()


def random_end_states(n, seed=5):
    rng = np.random.default_rng(seed)
    ends = np.zeros((n, rapidplan.COLUMNS))
    ends[:, 0:3] = rng.uniform(-8, 8, (n, 3)) * [1, 1, 0.3]
    ends[:, 3:6] = rng.uniform(-2, 2, (n, 3))
    ends[:, 9:12] = ends[:, 0:3] + rng.uniform(-4, 4, (n, 3))
    ends[:, 12:15] = rng.uniform(-1, 1, (n, 3))
    ends[:, 18] = rng.uniform(0.5, 2.0, n)
    return ends


def check_generated(client, ends, scene, free_acceleration):
    """Check on the same end states as generated items, as LABEL_DTYPE records."""
    request = pb.CheckRequest(limits=LIMITS, convex=scene)
    for r in ends:
        g = request.items.add().generated
        for field, k in (("position", 0), ("velocity", 3), ("acceleration", 6)):
            getattr(g.initial, field).CopyFrom(pb.Vec3(x=r[k], y=r[k + 1], z=r[k + 2]))
        for field, k in (("end_position", 9), ("end_velocity", 12), ("end_acceleration", 15)):
            getattr(g.spec, field).CopyFrom(pb.Vec3(x=r[k], y=r[k + 1], z=r[k + 2]))
        g.spec.free_acceleration.CopyFrom(pb.Axes(x=free_acceleration, y=free_acceleration,
                                                  z=free_acceleration))
        g.spec.duration = r[18]
    response = client.stub.Check(request, timeout=60)
    out = np.empty(len(ends), dtype=rapidplan.LABEL_DTYPE)
    for field in ("feasibility", "fast", "bounds", "ground_truth"):
        out[field] = [getattr(x, field) for x in response.results]
    return out


@pytest.mark.parametrize("free_acceleration", [False, True])
def test_end_states_equal_check_generated(server, free_acceleration):
    scene = forest(seed=8)
    ends = random_end_states(3000)
    free = (free_acceleration,) * 3
    with rapidplan.Client(server.address, timeout=60) as client:
        expected = check_generated(client, ends, scene, free_acceleration)
        one_call = client.label(end_states=ends, scene=scene, limits=LIMITS, free_acceleration=free)
        streamed = client.label(end_states=ends, scene=scene, limits=LIMITS, free_acceleration=free,
                                chunk_rows=700)
        assert_same_labels(one_call, expected, False)
        assert_same_labels(streamed, expected, False)
        fast = one_call["fast"]
        assert (fast == rapidplan.FREE).any() and (fast == rapidplan.COLLIDES).any()
        with pytest.raises(ValueError):
            client.label(ends, scene, LIMITS, end_states=ends)
        bad = ends.copy()
        bad[1234, 13] = np.nan
        with pytest.raises(rapidplan.RapidplanError) as e:
            client.label(end_states=bad, scene=scene, limits=LIMITS, chunk_rows=1000)
        for part in ("chunk 1", "end_states row 234", "end_velocity.y", "column 13", "NaN"):
            assert part in e.value.message


def test_two_servers_give_one_servers_labels(server, second_server):
    scene = forest(seed=3)
    rows = random_rows(9000, seed=4)
    with rapidplan.Client(server.address, timeout=60) as one:
        expected = one.label(rows, scene, LIMITS, chunk_rows=1000)
    with rapidplan.Client(server.address + "," + second_server.address, timeout=60) as two:
        labels = two.label(rows, scene, LIMITS, chunk_rows=1000)
        assert labels.tobytes() == expected.tobytes()  # NaN clearances included
        # Row 3500: chunk 3, the second server's chunk 1 (its row 500).
        bad = rows.copy()
        bad[3500, 0] = np.inf
        with pytest.raises(rapidplan.RapidplanError) as e:
            two.label(bad, scene, LIMITS, chunk_rows=1000)
        for part in ("chunk 3 (rows from 3000, %s's chunk 1)" % second_server.address,
                     "row 500", "infinite"):
            assert part in e.value.message


def test_round_robin_target_gives_one_servers_labels(server, second_server):
    """A URI naming two servers (as a DNS name with two records would): a LabelStream to each,
    the setup sent once on each, merged in order; a dns: name (localhost) likewise."""
    scene = forest(seed=6)
    rows = random_rows(12000, seed=7)
    with rapidplan.Client(server.address, timeout=60) as one:
        expected = one.label(rows, scene, LIMITS, chunk_rows=1000)

    def calls(s):
        with rapidplan.Client(s.address, timeout=10) as c:
            return dict(c.stub.GetStats(pb.GetStatsRequest()).calls_by_method_and_code)

    before = [calls(s) for s in (server, second_server)]
    target = "ipv4:%s,%s" % (server.address, second_server.address)
    with rapidplan.Client(target, timeout=60) as both:
        labels = both.label(rows, scene, LIMITS, chunk_rows=500)
        assert labels.tobytes() == expected.tobytes()
        # Each server had one stream of the job, and no Label call.
        after = [calls(s) for s in (server, second_server)]
        for s, b, a in zip((server, second_server), before, after):
            assert a.get("LabelStream/OK", 0) == b.get("LabelStream/OK", 0) + 1, s.address
            assert a.get("Label/OK", 0) == b.get("Label/OK", 0), s.address
        bad = rows.copy()
        bad[7777, 4] = np.nan  # chunk 15 of 500-row chunks, its row 277
        with pytest.raises(rapidplan.RapidplanError) as e:
            both.label(bad, scene, LIMITS, chunk_rows=500)
        for part in ("chunk 15 (rows from 7500, ipv4:%s's chunk 7)" % second_server.address,
                     "row 277", "initial.velocity.y", "NaN"):
            assert part in e.value.message
    port = server.address.rsplit(":", 1)[1]
    with rapidplan.Client("dns:///localhost:" + port, timeout=60) as named:
        labels = named.label(rows, scene, LIMITS, chunk_rows=2000)
        assert labels.tobytes() == expected.tobytes()


def test_depth_scene_label_equals_check(server):
    width, height = 64, 48
    depth = np.full((height, width), 4.0, dtype=np.float32)
    depth[:, :20] = 1.2  # a nearer wall on the left
    scene = rapidplan.depth_scene((width, height, 40, 40, 32, 24), depth=depth)
    rng = np.random.default_rng(5)
    n = 300
    rows = np.zeros((n, rapidplan.COLUMNS))
    rows[:, 3:6] = rng.uniform(-0.3, 0.3, (n, 3)) + [0, 0, 1.5]
    rows[:, 9:18] = rng.uniform(-1, 1, (n, 9))
    rows[:, 18] = rng.uniform(0.3, 1.5, n)
    with rapidplan.Client(server.address, timeout=60) as client:
        expected = check(client, rows, scene, ground_truth=True)
        labels = client.label(rows, scene, LIMITS, ground_truth=True)
    assert_same_labels(labels, expected, ground_truth=True)
    assert (labels["fast"] == rapidplan.FREE).any() and (labels["fast"] == rapidplan.COLLIDES).any()


def test_bad_input(server):
    scene = forest()
    rows = random_rows(3000)
    with rapidplan.Client(server.address, timeout=60) as client:
        with pytest.raises(ValueError, match=r"shape \(N, 19\), got \(3000, 18\)"):
            client.label(rows[:, :18], scene, LIMITS)
        with pytest.raises(ValueError):
            client.label([[0.0] * 19, [0.0] * 18], scene, LIMITS)  # ragged
        bad = rows.copy()
        bad[2100, 11] = np.nan
        with pytest.raises(rapidplan.RapidplanError) as e:
            client.label(bad, scene, LIMITS, chunk_rows=1000)
        assert e.value.code.name == "INVALID_ARGUMENT"
        for part in ("chunk 2", "row 100", "alpha.z", "NaN"):
            assert part in e.value.message
        bad[2100, 11] = 0
        bad[5, 18] = -1
        with pytest.raises(rapidplan.RapidplanError, match=r"row 5\.duration.*positive"):
            client.label(bad, scene, LIMITS)
        with pytest.raises(rapidplan.RapidplanError, match=r"chunk 0.*6000 rows.*limit is 5000"):
            client.label(random_rows(12000), scene, LIMITS, chunk_rows=6000)
        with pytest.raises(rapidplan.RapidplanError, match=r"setup.limits.thrust_max"):
            client.label(rows, scene, rapidplan.limits(thrust_min=10, thrust_max=5))
        # The server still answers.
        assert client.info().threads == 2
        assert len(client.label(rows, scene, LIMITS)) == 3000


def test_plan_and_evaluate(server):
    scene = rapidplan.convex_scene([rapidplan.sphere((3, 0, 0), 0.8)])
    state = ((0, 0, 0), (1, 0, 0), (0, 0, 0))
    with rapidplan.Client(server.address, timeout=60) as client:
        result = client.plan(state, scene, LIMITS, box=((4, -2, -1), (6, 2, 1)), duration=(2, 4),
                             max_candidates=2000, seed=1)
        assert result.found and result.stats.candidates == 2000
        row = result.trajectory
        t = np.linspace(0, row[18], 50)
        e = rapidplan.evaluate(row, t)
        np.testing.assert_allclose(e["position"][0], state[0], atol=1e-12)
        np.testing.assert_allclose(e["velocity"][0], state[1], atol=1e-12)
        assert 4 <= e["position"][-1][0] <= 6
        assert np.linalg.norm(e["velocity"][-1]) < 1e-6  # at rest
        assert (e["thrust"] >= LIMITS.thrust_min - 1e-9).all()
        assert (e["thrust"] <= LIMITS.thrust_max + 1e-9).all()
        assert (e["body_rate"] <= LIMITS.body_rate_max + 1e-9).all()
        # The planner's answer labels FREE and feasible.
        labels = client.label(row[None, :], scene, LIMITS, ground_truth=True)
        assert labels["fast"][0] == rapidplan.FREE and labels["ground_truth"][0] == rapidplan.FREE
        assert labels["feasibility"][0] == rapidplan.FEASIBLE
        with pytest.raises(rapidplan.RapidplanError, match="sampler.duration"):
            client.plan(state, scene, LIMITS, box=((4, -2, -1), (6, 2, 1)), duration=(0, 1))


def test_stream_session(server):
    scene = rapidplan.convex_scene([rapidplan.sphere((3, 0, 0), 0.8)])

    def frames():
        for k in range(1, 6):
            yield server_client.plan_request(((0.1 * k, 0, 0), (1, 0, 0), (0, 0, 0)), scene, LIMITS,
                                             box=((4, -2, -1), (6, 2, 1)), duration=(2, 4),
                                             max_candidates=500, seed=k, frame_id=k)

    with rapidplan.Client(server.address, timeout=60) as server_client:
        replies = list(server_client.stream(frames()))
        assert replies
        ids = [r.response.frame_id for r in replies]
        assert ids == sorted(ids) and ids[-1] == 5  # the last frame is always answered
        assert len(replies) + sum(r.response.frames_dropped for r in replies) == 5
        for r in replies:
            assert r.found and r.trajectory.shape == (19,)
            assert abs(r.trajectory[0] - 0.1 * r.response.frame_id) < 1e-12
        bad = server_client.plan_request(((0, 0, 0), (1, 0, 0), (0, 0, 0)), scene, LIMITS,
                                         box=((4, -2, -1), (6, 2, 1)), duration=(2, 4), frame_id=9)
        bad.state.velocity.x = float("nan")
        with pytest.raises(rapidplan.RapidplanError, match="frame_id 9.*state.velocity.x is NaN"):
            list(server_client.stream(iter([bad])))


def test_token_is_sent_and_refused_server_errors_surface(server):
    # A server without --token-file ignores the header; the call works.
    with rapidplan.Client(server.address, token="secret", timeout=30) as client:
        assert client.info().version
    with rapidplan.Client("127.0.0.1:1", timeout=2) as client:
        with pytest.raises(rapidplan.RapidplanError) as e:
            client.info()
        assert e.value.code.name in ("UNAVAILABLE", "DEADLINE_EXCEEDED")


def test_min_jerk_matches_the_servers_primitive(server):
    rng = np.random.default_rng(9)
    n = 50
    p0, v0, a0, pT, vT, aT = (rng.uniform(-4, 4, (n, 3)) for _ in range(6))
    T = rng.uniform(0.2, 4, n)
    rows = rapidplan.min_jerk(p0, v0, a0, pT, vT, aT, T)
    request = pb.CheckRequest(limits=LIMITS, convex=forest())
    for k in range(n):
        g = request.items.add().generated
        for msg, v in ((g.initial.position, p0[k]), (g.initial.velocity, v0[k]),
                       (g.initial.acceleration, a0[k]), (g.spec.end_position, pT[k]),
                       (g.spec.end_velocity, vT[k]), (g.spec.end_acceleration, aT[k])):
            msg.x, msg.y, msg.z = v
        g.spec.duration = T[k]
    with rapidplan.Client(server.address, timeout=60) as client:
        response = client.stub.Check(request, timeout=60)
    served = np.array([rapidplan.rows_from_trajectory(r.trajectory) for r in response.results])
    np.testing.assert_allclose(rows, served, rtol=1e-12, atol=1e-9)
    end = [rapidplan.evaluate(rows[k], T[k]) for k in range(n)]
    np.testing.assert_allclose([e["position"][0] for e in end], pT, atol=1e-8)
    np.testing.assert_allclose([e["velocity"][0] for e in end], vT, atol=1e-8)


def test_tls_and_token(tmp_path):
    """Client(tls=root PEM, token=...) against a TLS server that checks a bearer token."""
    import subprocess

    from conftest import Server

    d = str(tmp_path) + "/"

    def run(command):
        subprocess.run(command, shell=True, check=True, capture_output=True)

    key = "-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes"
    run("openssl req -x509 %s -keyout %sca.key -out %sca.pem -days 1 -subj /CN=rapidplan-py-ca"
        % (key, d, d))
    with open(d + "server.ext", "w") as f:
        f.write("subjectAltName=DNS:localhost,IP:127.0.0.1\nextendedKeyUsage=serverAuth\n")
    run("openssl req %s -keyout %sserver.key -out %sserver.csr -subj /CN=localhost" % (key, d, d))
    run("openssl x509 -req -in {0}server.csr -CA {0}ca.pem -CAkey {0}ca.key -CAcreateserial "
        "-days 1 -out {0}server.pem -extfile {0}server.ext".format(d))
    with open(d + "token", "w") as f:
        f.write("py-token\n")
    server = Server("--threads", "1", "--tls-cert", d + "server.pem", "--tls-key", d + "server.key",
                    "--token-file", d + "token")
    try:
        with open(d + "ca.pem", "rb") as f:
            ca = f.read()
        rows = random_rows(100)
        with rapidplan.Client(server.address, tls=ca, token="py-token", timeout=30) as client:
            assert client.info().threads == 1
            assert len(client.label(rows, forest(), LIMITS)) == 100
            assert len(client.label(rows, forest(), LIMITS, chunk_rows=30)) == 100  # a stream
        with rapidplan.Client(server.address, tls=ca, token="wrong", timeout=30) as client:
            with pytest.raises(rapidplan.RapidplanError) as e:
                client.label(rows, forest(), LIMITS)
            assert e.value.code.name == "UNAUTHENTICATED" and "wrong bearer token" in e.value.message
        with rapidplan.Client(server.address, timeout=5) as plaintext:
            with pytest.raises(rapidplan.RapidplanError):
                plaintext.info()
    finally:
        server.stop()

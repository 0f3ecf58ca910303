"""The gRPC client: Client.label (Label / LabelStream), Client.plan, Client.stream, Client.info."""

import collections
import socket
import threading
from typing import Iterable, Iterator, Optional, Sequence, Tuple, Union

import grpc
import numpy as np

from rapidplan.trajectories import COLUMNS, rows_from_trajectory
from rapidplan.v1 import planner_pb2 as pb
from rapidplan.v1 import planner_pb2_grpc as pb_grpc

# Label values (rapidplan.v1.Label) and feasibility values (rapidplan.v1.Feasibility).
FREE, COLLIDES, UNDECIDED, NOT_CHECKED = 1, 2, 3, 4
FEASIBLE, INFEASIBLE = 1, 2

# What label() returns per trajectory (the layout `rapidplan-client check --output` writes):
# labels as the enum values above, clearance (m) and first_contact_time (s) NaN where they do not
# apply (no ground truth; first_contact_time unless ground_truth is COLLIDES).
LABEL_DTYPE = np.dtype([("feasibility", "u1"), ("fast", "u1"), ("bounds", "u1"),
                        ("ground_truth", "u1"), ("query_limit_reached", "u1"),
                        ("clearance", "<f8"), ("first_contact_time", "<f8")])

PlanResult = collections.namedtuple("PlanResult", "found trajectory cost stats response")
PlanResult.__doc__ = """found: bool; trajectory: a (19,) row or None (PlanStream: the session's
last one when response.fallback); cost: float; stats: the PlanStats message; response: the whole
PlanResponse."""

_MAX_MESSAGE = 256 << 20


class RapidplanError(Exception):
    """A call the server refused or failed: `code` (grpc.StatusCode) and `message` (the server's
    own, e.g. "chunk 2 (stream rows from 1400): row 100.beta.y (column 13) is NaN")."""

    def __init__(self, code, message):
        super().__init__("%s: %s" % (code.name, message))
        self.code = code
        self.message = message


def _error(e):
    return RapidplanError(e.code(), e.details() or "")


_URI_SCHEMES = ("dns:", "ipv4:", "ipv6:", "unix:")


def _is_uri(target):
    return "://" in target or target.startswith(_URI_SCHEMES)


def _addresses(target):
    """'a:1,b:2' -> ['a:1', 'b:2']; a single address or a gRPC URI (dns:..., ipv4:a,b) as it is."""
    if "," in target and not _is_uri(target):
        return [t.strip() for t in target.split(",")]
    return [target]


def _server_targets(target):
    """The servers a URI target names, one target each, and the authority for channels to them:
    'ipv4:a:1,b:2' -> ['ipv4:a:1', 'ipv4:b:2']; 'dns:///name:port' (or 'dns:name:port') resolved
    now by the system resolver into 'ipv4:IP:port' / 'ipv6:[IP]:port', authority 'name:port'.
    (None, None) for what is not expanded (a dns: target with its own DNS server, unix:, other
    schemes). Raises RapidplanError (UNAVAILABLE) for a name that does not resolve."""
    for scheme in ("ipv4:", "ipv6:"):
        if target.startswith(scheme):
            return [scheme + a.strip() for a in target[5:].split(",") if a.strip()], None
    if not target.startswith("dns:"):
        return None, None
    name = target[4:]
    if name.startswith("//"):
        if not name.startswith("///"):
            return None, None
        name = name[3:]
    if "]" in name or ":" not in name:
        return None, None
    host, port = name.rsplit(":", 1)
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as e:
        raise RapidplanError(grpc.StatusCode.UNAVAILABLE, "%s: %s" % (target, e)) from None
    out = []
    for family, _, _, _, sockaddr in infos:
        address = ("ipv4:%s:%s" % (sockaddr[0], port) if family == socket.AF_INET
                   else "ipv6:[%s]:%s" % (sockaddr[0], port))
        if address not in out:
            out.append(address)
    return out, name


class Client:
    """A connection to one rapidplan-server, or to several: a comma list of addresses (label()
    opens a LabelStream to each, the setup sent once on each, deals its chunks out over them in
    turn and merges the results in order), or a gRPC URI naming several (`dns:///name:port` with
    many records, e.g. a Kubernetes headless Service; `ipv4:a:1,b:2`), which gets the round_robin
    policy for every call; label() opens a LabelStream to each of its addresses as for a comma
    list (a dns: name's as it resolves when label() starts, those that accept a connection within
    5 s). A URI it does not expand (a dns: target with its own DNS server, unix:, other schemes):
    label() sends its chunks as Label calls, `window` in flight, which gRPC spreads.

    tls: False for plaintext, True for TLS with the system's roots, PEM root certificates (bytes),
    or grpc.ChannelCredentials. token: sent as "authorization: Bearer <token>" on every call.
    timeout: the default deadline of a call, in seconds (None: no deadline)."""

    def __init__(self, target: str,
                 tls: Union[bool, bytes, "grpc.ChannelCredentials"] = False,
                 token: Optional[str] = None, timeout: Optional[float] = None):
        self.target = target
        self.timeout = timeout
        self._metadata = (("authorization", "Bearer " + token),) if token else None
        if tls is True:
            credentials = grpc.ssl_channel_credentials()
        elif isinstance(tls, (bytes, bytearray)):
            credentials = grpc.ssl_channel_credentials(root_certificates=bytes(tls))
        elif isinstance(tls, grpc.ChannelCredentials):
            credentials = tls
        elif tls:
            raise TypeError("tls: False, True, PEM root certificates (bytes) or ChannelCredentials")
        else:
            credentials = None
        self._credentials = credentials
        options = [("grpc.max_receive_message_length", _MAX_MESSAGE),
                   ("grpc.max_send_message_length", _MAX_MESSAGE)]
        self._balanced = _is_uri(target)
        self._options = list(options)
        if self._balanced:
            options.append(("grpc.service_config",
                            '{"loadBalancingConfig": [{"round_robin": {}}]}'))
        self._channels = []
        for address in _addresses(target):
            if credentials is None:
                self._channels.append(grpc.insecure_channel(address, options=options))
            else:
                self._channels.append(grpc.secure_channel(address, credentials, options=options))
        self._stubs = [pb_grpc.PlannerStub(c) for c in self._channels]
        self.stub = self._stubs[0]  # the raw stub (rapidplan.v1 messages), for anything else

    def close(self):
        for channel in self._channels:
            channel.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _timeout(self, timeout):
        return self.timeout if timeout is None else timeout

    def info(self, timeout: Optional[float] = None) -> pb.ServerInfo:
        """GetServerInfo of the (first) server: the ServerInfo message."""
        try:
            return self.stub.GetServerInfo(pb.GetServerInfoRequest(), timeout=self._timeout(timeout),
                                           metadata=self._metadata)
        except grpc.RpcError as e:
            raise _error(e) from None

    # ---------- labelling ----------

    def label(self, trajectories: Optional[np.ndarray] = None,
              scene: Union[pb.ConvexScene, pb.DepthScene, None] = None,
              limits: Optional[pb.VehicleLimits] = None, ground_truth: bool = False,
              skip_fast: bool = False, gravity: Optional[Sequence[float]] = None,
              tolerance: float = 0.0, state_frame: Optional[int] = None, threads: int = 0,
              chunk_rows: int = 4096, window: int = 8, timeout: Optional[float] = None,
              end_states: Optional[np.ndarray] = None,
              free_position: Sequence[bool] = (False, False, False),
              free_velocity: Sequence[bool] = (False, False, False),
              free_acceleration: Sequence[bool] = (False, False, False)) -> np.ndarray:
        """Labels trajectories: a (N, 19) array of rows (float64; see rapidplan.trajectories), or
        instead end_states: a (N, 19) array of initial position, velocity, acceleration, end
        position, velocity, acceleration and duration per row, from which the server generates the
        minimum-jerk trajectories (Check's generated items; free_position, free_velocity and
        free_acceleration: the end axes left free, for every row). Exactly one of the two.

        scene: a ConvexScene (convex_scene()) or a DepthScene (depth_scene(); rows then in the
        camera frame unless state_frame is FRAME_WORLD). limits: a VehicleLimits (limits()).
        Returns a structured array of N LABEL_DTYPE records in row order: the labels Check gives
        for the same trajectories. N <= chunk_rows: one Label call; more: one LabelStream of
        chunk_rows-row chunks per server (a comma list's, an ipv4: URI's, a dns: name's
        addresses), the setup on each stream's first, chunks dealt out in turn (a URI target it
        does not expand: Label calls of chunk_rows rows, `window` in flight, spread by
        round_robin). Raises ValueError for an
        array of the wrong shape, RapidplanError for what the server refuses (a NaN row, a chunk
        over its limit: the message names the chunk and row)."""
        if (trajectories is None) == (end_states is None):
            raise ValueError("give exactly one of trajectories and end_states")
        if scene is None or limits is None:
            raise TypeError("label() needs a scene and limits")
        name = "trajectories" if end_states is None else "end_states"
        rows = np.asarray(trajectories if end_states is None else end_states, dtype="<f8")
        if rows.ndim != 2 or rows.shape[1] != COLUMNS:
            raise ValueError("%s must have shape (N, %d), got %s" % (name, COLUMNS, rows.shape))
        rows = np.ascontiguousarray(rows)
        if end_states is None:
            def field(data):
                return {"trajectories": pb.TrajectoryRows(data=data)}
        else:
            axes = [pb.Axes(x=bool(a[0]), y=bool(a[1]), z=bool(a[2]))
                    for a in (free_position, free_velocity, free_acceleration)]

            def field(data):
                return {"end_states": pb.EndStateRows(data=data, free_position=axes[0],
                                                      free_velocity=axes[1],
                                                      free_acceleration=axes[2])}
        if chunk_rows < 1:
            raise ValueError("chunk_rows must be at least 1")
        setup = pb.LabelSetup(limits=limits, skip_fast=skip_fast, ground_truth=ground_truth,
                              ground_truth_tolerance=tolerance, threads=threads)
        if isinstance(scene, pb.ConvexScene):
            setup.convex.CopyFrom(scene)
        elif isinstance(scene, pb.DepthScene):
            setup.depth.CopyFrom(scene)
        else:
            raise TypeError("scene must be a rapidplan.v1 ConvexScene or DepthScene")
        if gravity is not None:
            setup.gravity.CopyFrom(pb.Vec3(x=gravity[0], y=gravity[1], z=gravity[2]))
        if state_frame is not None:
            setup.state_frame = state_frame
        n = rows.shape[0]
        out = np.empty(n, dtype=LABEL_DTYPE)
        if n == 0:
            return out
        timeout = self._timeout(timeout)
        if n <= chunk_rows:
            request = pb.LabelRequest(setup=setup, **field(rows.tobytes()))
            try:
                response = self.stub.Label(request, timeout=timeout, metadata=self._metadata)
            except grpc.RpcError as e:
                raise _error(e) from None
            _fill(out, 0, response.results)
            return out

        starts = list(range(0, n, chunk_rows))
        stubs, names, channels = self._stubs, _addresses(self.target), []
        if self._balanced:
            targets, authority = _server_targets(self.target)
            if targets is None:
                self._label_calls(rows, field, setup, starts, chunk_rows, window, timeout, out)
                return out
            channels, names = self._server_channels(targets, authority)
            stubs = [pb_grpc.PlannerStub(c) for c in channels]
        try:
            self._label_streams(rows, field, setup, starts, chunk_rows, timeout, out, stubs, names)
        finally:
            for c in channels:
                c.close()
        return out

    def _server_channels(self, targets, authority):
        """A channel to each target (with the name's authority); for a resolved name, only the
        addresses that accept a connection within 5 s, as round_robin uses only ready ones."""
        options = [o for o in self._options if o[0] != "grpc.service_config"]
        if authority:
            options.append(("grpc.default_authority", authority))
            if self._credentials is not None:
                options.append(("grpc.ssl_target_name_override", authority.rsplit(":", 1)[0]))
        channels = []
        for t in targets:
            channels.append(grpc.insecure_channel(t, options=options) if self._credentials is None
                            else grpc.secure_channel(t, self._credentials, options=options))
        if not authority:
            return channels, targets
        ready, names = [], []
        for c, t in zip(channels, targets):
            try:
                grpc.channel_ready_future(c).result(timeout=5)
                ready.append(c)
                names.append(t)
            except grpc.FutureTimeoutError:
                c.close()
        if not ready:
            raise RapidplanError(grpc.StatusCode.UNAVAILABLE,
                                 "%s: none of its %d addresses accepted a connection within 5 s"
                                 % (self.target, len(targets)))
        return ready, names

    def _label_streams(self, rows, field, setup, starts, chunk_rows, timeout, out, stubs, names):
        """One LabelStream per stub, the setup on its first chunk, chunk k to stream k mod S."""
        servers = len(stubs)
        errors = [None] * servers
        calls = [None] * servers
        answered = [0] * servers
        lock = threading.Lock()

        def run(s):
            mine = starts[s::servers]

            def chunks():
                for k, start in enumerate(mine):
                    chunk = pb.LabelChunk(**field(rows[start:start + chunk_rows].tobytes()))
                    if k == 0:
                        chunk.setup.CopyFrom(setup)
                    yield chunk

            try:
                with lock:
                    calls[s] = stubs[s].LabelStream(chunks(), timeout=timeout,
                                                    metadata=self._metadata)
                    if any(errors):
                        calls[s].cancel()
                for result in calls[s]:
                    _fill(out, mine[result.chunk_index], result.results)
                    answered[s] += 1
            except grpc.RpcError as e:
                with lock:
                    errors[s] = _error(e)
                    for call in calls:  # one failed: the job is over
                        if call is not None:
                            call.cancel()
                if servers > 1:
                    # The server numbers its own stream's chunks: say which of the job's chunks
                    # failed (the stream's first unanswered one) and where.
                    k = answered[s] * servers + s
                    errors[s].message = ("chunk %d (rows from %d, %s's chunk %d): %s"
                                         % (k, k * chunk_rows, names[s], answered[s],
                                            errors[s].message))
                    errors[s].args = ("%s: %s" % (errors[s].code.name, errors[s].message),)

        if servers == 1:
            run(0)
        else:
            workers = [threading.Thread(target=run, args=(s,)) for s in range(servers)]
            for w in workers:
                w.start()
            for w in workers:
                w.join()
        failures = [e for e in errors if e is not None]
        for e in failures:  # the first that is not the others' cancelling
            if e.code != grpc.StatusCode.CANCELLED:
                raise e
        if failures:
            raise failures[0]
        return out

    def _label_calls(self, rows, field, setup, starts, chunk_rows, window, timeout, out):
        """Label calls of one chunk each, at most `window` in flight, results taken in order."""
        pending = collections.deque()
        next_chunk = 0
        try:
            while next_chunk < len(starts) or pending:
                while next_chunk < len(starts) and len(pending) < max(1, window):
                    start = starts[next_chunk]
                    request = pb.LabelRequest(
                        setup=setup, **field(rows[start:start + chunk_rows].tobytes()))
                    pending.append((next_chunk, self.stub.Label.future(
                        request, timeout=timeout, metadata=self._metadata)))
                    next_chunk += 1
                k, future = pending.popleft()
                try:
                    response = future.result()
                except grpc.RpcError as e:
                    error = _error(e)
                    error.message = "chunk %d (rows from %d): %s" % (k, starts[k], error.message)
                    error.args = ("%s: %s" % (error.code.name, error.message),)
                    raise error from None
                _fill(out, starts[k], response.results)
        finally:
            for _, future in pending:
                future.cancel()

    # ---------- planning ----------

    def plan_request(self, state, scene, limits, box=None, depth_range=None, duration=(1.0, 3.0),
                     end="at_rest", max_candidates=1000, time_ms=0.0, seed=0, gravity=None,
                     state_frame=None, threads=0, sample_points=0, frame_id=0):
        """The PlanRequest plan() sends (for stream(), or to adjust before sending)."""
        position, velocity, acceleration = state
        request = pb.PlanRequest(limits=limits, frame_id=int(frame_id))
        request.state.position.CopyFrom(_vec(position))
        request.state.velocity.CopyFrom(_vec(velocity))
        request.state.acceleration.CopyFrom(_vec(acceleration))
        if isinstance(scene, pb.ConvexScene):
            request.convex.CopyFrom(scene)
            if box is None:
                raise ValueError("plan: a convex scene needs box=(min, max) for the end points")
            request.sampler.box.min.CopyFrom(_vec(box[0]))
            request.sampler.box.max.CopyFrom(_vec(box[1]))
        elif isinstance(scene, pb.DepthScene):
            request.depth.CopyFrom(scene)
            if depth_range is None:
                raise ValueError("plan: a depth scene needs depth_range=(min, max) for the end points")
            request.sampler.pixel.depth.min, request.sampler.pixel.depth.max = depth_range
        else:
            raise TypeError("scene must be a rapidplan.v1 ConvexScene or DepthScene")
        request.sampler.duration.min, request.sampler.duration.max = duration
        ends = {"at_rest": pb.END_CONDITION_AT_REST,
                "free_acceleration": pb.END_CONDITION_FREE_ACCELERATION,
                "free_velocity_and_acceleration": pb.END_CONDITION_FREE_VELOCITY_AND_ACCELERATION}
        if end not in ends:
            raise ValueError("end must be one of %s" % ", ".join(ends))
        request.sampler.end = ends[end]
        request.cost.min_jerk.SetInParent()
        request.budget.max_candidates = int(max_candidates)
        request.budget.time_ms = float(time_ms)
        request.budget.seed = int(seed)
        request.budget.threads = int(threads)
        request.sample_points = int(sample_points)
        if gravity is not None:
            request.gravity.CopyFrom(_vec(gravity))
        if state_frame is not None:
            request.state_frame = state_frame
        return request

    def plan(self, state: Tuple[Sequence[float], Sequence[float], Sequence[float]],
             scene: Union[pb.ConvexScene, pb.DepthScene], limits: pb.VehicleLimits,
             timeout: Optional[float] = None, **options) -> PlanResult:
        """Plans from state = (position, velocity, acceleration) (each 3 values) in a scene.

        Convex scenes draw end points from box = (min xyz, max xyz); depth scenes (camera frame
        unless state_frame is FRAME_WORLD) from pixels at depths depth_range = (min, max) m.
        duration: (min, max) s; end: "at_rest", "free_acceleration" or
        "free_velocity_and_acceleration". The budget: max_candidates and/or time_ms; seed,
        threads, sample_points, gravity as in PlanRequest. Returns a PlanResult; its trajectory is
        a (19,) row, for evaluate()."""
        request = self.plan_request(state, scene, limits, **options)
        try:
            response = self.stub.Plan(request, timeout=self._timeout(timeout),
                                      metadata=self._metadata)
        except grpc.RpcError as e:
            raise _error(e) from None
        return _plan_result(response)

    def stream(self, frames: Iterable[pb.PlanRequest],
               timeout: Optional[float] = None) -> Iterator[PlanResult]:
        """A receding-horizon session (PlanStream): frames is an iterable of PlanRequest messages
        (plan_request(..., frame_id=k)), sent as it yields them; yields a PlanResult per reply.
        The server plans the newest frame and drops stale ones (response.frame_id,
        response.frames_dropped); a frame with no solution carries the session's last one
        (response.fallback). Raises RapidplanError when the session ends with an error."""
        try:
            for response in self.stub.PlanStream(iter(frames), timeout=self._timeout(timeout),
                                                 metadata=self._metadata):
                yield _plan_result(response)
        except grpc.RpcError as e:
            raise _error(e) from None


def _plan_result(response):
    trajectory = rows_from_trajectory(response.trajectory) if response.HasField("trajectory") else None
    return PlanResult(response.found, trajectory, response.cost, response.stats, response)


def _vec(v):
    x, y, z = (float(c) for c in v)
    return pb.Vec3(x=x, y=y, z=z)


def _fill(out, start, columns):
    """Copies one call's or chunk's LabelColumns into out[start:start + count]."""
    count = columns.count
    part = out[start:start + count]
    part["feasibility"] = np.frombuffer(columns.feasibility, dtype=np.uint8)
    part["fast"] = np.frombuffer(columns.fast, dtype=np.uint8)
    part["bounds"] = np.frombuffer(columns.bounds, dtype=np.uint8)
    if columns.ground_truth:
        part["ground_truth"] = np.frombuffer(columns.ground_truth, dtype=np.uint8)
        part["query_limit_reached"] = np.frombuffer(columns.ground_truth_query_limit_reached,
                                                    dtype=np.uint8)
        part["clearance"] = np.frombuffer(columns.clearance, dtype="<f8")
        part["first_contact_time"] = np.frombuffer(columns.first_contact_time, dtype="<f8")
    else:
        part["ground_truth"] = NOT_CHECKED
        part["query_limit_reached"] = 0
        part["clearance"] = np.nan
        part["first_contact_time"] = np.nan

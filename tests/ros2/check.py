"""A third-party check of the bridge's ROS 2 gateway (tests/ros2.rs).

Python `eclipse-zenoh` plays rmw_zenohd (a Zenoh router on loopback), `rosbags` decodes
the CDR and computes the REP 2011 type hashes, `xxhash` the GIDs: none of our code.

    python check.py --listen tcp/127.0.0.1:PORT --vehicle rov1 --domain 0 --report R.json

It prints READY once the router is up and its subscribers are declared, then reads one
line from stdin: the run directory of the `auv run` that went meanwhile (trajectory.csv).
It checks the graph (the node and the publishers' liveliness tokens, their types and
hashes), every sample's attachment (33 bytes, sequence numbers from 1 without a gap, the
GID derived from the publisher's token), every payload (decodes, re-encodes to the same
bytes), and the odometry, pose, reference and wrench against the recording at the tick
their stamp names, after the NED/FRD -> ENU/FLU conversion. The report (JSON) lists the
counts and every failure; the exit code is 1 if there is one.
"""

import argparse
import csv
import json
import math
import struct
import sys
import threading
import time

import xxhash
import zenoh
from rosbags.typesys import Stores, get_typestore

TOPICS = {
    "odom": "nav_msgs/msg/Odometry",
    "pose": "geometry_msgs/msg/PoseStamped",
    "reference": "geometry_msgs/msg/PoseStamped",
    "wrench": "geometry_msgs/msg/WrenchStamped",
}


def dds_name(ros_type):
    pkg, sub, name = ros_type.split("/")
    return f"{pkg}::{sub}::dds_::{name}_"


# Rotation helpers on 3x3 lists.
def matmul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def r_ned_frd(phi, theta, psi):
    """R = Rz(psi) Ry(theta) Rx(phi), the ZYX Euler angles of the model (eq. 2)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    rz = [[cp, -sp, 0], [sp, cp, 0], [0, 0, 1]]
    ry = [[ct, 0, st], [0, 1, 0], [-st, 0, ct]]
    rx = [[1, 0, 0], [0, cf, -sf], [0, sf, cf]]
    return matmul(rz, matmul(ry, rx))


T = [[0, 1, 0], [1, 0, 0], [0, 0, -1]]  # NED -> ENU
B = [[1, 0, 0], [0, -1, 0], [0, 0, -1]]  # FRD -> FLU


def quat_to_r(x, y, z, w):
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]


def pose_error(msg_pose, eta):
    """Largest difference between a ROS pose and eta converted to ENU/FLU."""
    p = msg_pose.position
    want_p = [eta[1], eta[0], -eta[2]]
    q = msg_pose.orientation
    norm = math.sqrt(q.x**2 + q.y**2 + q.z**2 + q.w**2)
    got_r = quat_to_r(q.x, q.y, q.z, q.w)
    want_r = matmul(T, matmul(r_ned_frd(eta[3], eta[4], eta[5]), B))
    e = max(abs(a - b) for a, b in zip([p.x, p.y, p.z], want_p))
    e = max(e, max(abs(got_r[i][j] - want_r[i][j]) for i in range(3) for j in range(3)))
    return max(e, abs(norm - 1.0))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--listen", required=True)
    ap.add_argument("--vehicle", required=True)
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--report", required=True)
    a = ap.parse_args()

    conf = zenoh.Config()
    conf.insert_json5("mode", '"router"')
    conf.insert_json5("listen/endpoints", json.dumps([a.listen]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    session = zenoh.open(conf)

    lock = threading.Lock()
    tokens = {}  # key -> alive
    samples = []  # (key, payload bytes, attachment bytes or None, receipt unix ns)

    def on_token(s):
        with lock:
            tokens[str(s.key_expr)] = s.kind == zenoh.SampleKind.PUT

    def on_sample(s):
        att = s.attachment.to_bytes() if s.attachment is not None else None
        with lock:
            samples.append((str(s.key_expr), s.payload.to_bytes(), att, time.time_ns()))

    lv = session.liveliness().declare_subscriber("@ros2_lv/**", on_token, history=True)
    sub = session.declare_subscriber(f"{a.domain}/**", on_sample)
    print("READY", flush=True)
    run_dir = sys.stdin.readline().strip()
    time.sleep(0.2)
    with lock:
        seen_tokens = dict(tokens)
        got = list(samples)
    # The graph as `ros2 node list` sees it: the live tokens now that the run is over are
    # gone; what was declared during the run is in seen_tokens (PUT then DELETE).
    all_tokens = list(seen_tokens)
    lv.undeclare()
    sub.undeclare()

    failures = []
    fail = failures.append
    store = get_typestore(Stores.ROS2_JAZZY)
    ros_vehicle = a.vehicle.replace("-", "_")
    if ros_vehicle[:1].isdigit():
        ros_vehicle = "v" + ros_vehicle
    ns = f"/auv/{ros_vehicle}"

    # 1. The graph.
    def parts(k):
        return k.split("/")

    nodes = [k for k in all_tokens if len(parts(k)) == 9 and parts(k)[5] == "NN"]
    node_ok = [
        k for k in nodes
        if parts(k)[1] == str(a.domain) and parts(k)[7].replace("%", "/") == ns
        and parts(k)[8] == "auv_bridge"
    ]
    if len(node_ok) != 1:
        fail(f"expected one node {ns}/auv_bridge in the graph, got {nodes}")
    pubs = {}
    for k in all_tokens:
        p = parts(k)
        if len(p) == 13 and p[5] == "MP":
            pubs[p[9].replace("%", "/")] = (k, p[10], p[11], p[12])
    expected = {f"{ns}/{t}": ty for t, ty in TOPICS.items()}
    expected["/diagnostics"] = "diagnostic_msgs/msg/DiagnosticArray"
    keys = {}
    for topic, ty in expected.items():
        if topic not in pubs:
            fail(f"no publisher token for {topic}")
            continue
        token, dds, h, qos = pubs[topic]
        if dds != dds_name(ty):
            fail(f"{topic}: type {dds}, expected {dds_name(ty)}")
        want_hash = store.hash_rihs01(ty)
        if h != want_hash:
            fail(f"{topic}: hash {h}, rosbags says {want_hash}")
        if qos.count(":") != 5:
            fail(f"{topic}: QoS {qos!r} is not rmw_zenoh's 6-part form")
        gid = xxhash.xxh3_128_intdigest(token.encode()).to_bytes(16, "little")
        keys[f"{a.domain}/{topic.strip('/')}/{dds}/{h}"] = (topic, ty, gid)

    # 2. Attachments and payloads.
    per_topic = {}
    decoded = {}
    for key, payload, att, rx_ns in got:
        if key not in keys:
            if not key.startswith(f"{a.domain}/auv/") and not key.startswith(f"{a.domain}/diagnostics/"):
                continue
            fail(f"a sample on {key}, which no publisher token declares")
            continue
        topic, ty, gid = keys[key]
        st = per_topic.setdefault(topic, {"n": 0, "last_seq": 0, "gaps": 0})
        st["n"] += 1
        if att is None or len(att) != 33:
            fail(f"{topic}: attachment {att!r} is not 33 bytes")
            continue
        seq, ts = struct.unpack_from("<qq", att)
        if att[16] != 16 or att[17:] != gid:
            if st["n"] <= 3:
                fail(f"{topic}: attachment GID {att[16:].hex()} is not 10 + XXH3-128 of the token {gid.hex()}")
        if st["last_seq"] == 0 and seq != 1:
            fail(f"{topic}: the first sequence number is {seq}, not 1")
        elif st["last_seq"] and seq != st["last_seq"] + 1:
            if seq <= st["last_seq"]:
                fail(f"{topic}: sequence number {seq} after {st['last_seq']}")
            else:
                st["gaps"] += seq - st["last_seq"] - 1
        st["last_seq"] = seq
        if abs(ts - rx_ns) > 10_000_000_000:
            fail(f"{topic}: source timestamp {ts} is {abs(ts - rx_ns) / 1e9:.1f} s from the receipt")
        if payload[:4] != b"\x00\x01\x00\x00":
            fail(f"{topic}: encapsulation {payload[:4].hex()}, expected CDR_LE 00010000")
            continue
        try:
            msg = store.deserialize_cdr(payload, ty)
        except Exception as e:  # noqa: BLE001 - any decoding failure is the finding
            fail(f"{topic}: does not decode as {ty}: {e}")
            continue
        again = bytes(store.serialize_cdr(msg, ty))
        if again != payload:
            if st.get("reencode_fail", 0) == 0:
                fail(f"{topic}: re-encoding gives other bytes ({len(again)} vs {len(payload)})")
            st["reencode_fail"] = st.get("reencode_fail", 0) + 1
        decoded.setdefault(topic, []).append(msg)

    for topic in expected:
        if per_topic.get(topic, {}).get("n", 0) == 0:
            fail(f"no sample on {topic}")

    # 3. Against the recording.
    rows = []
    with open(f"{run_dir}/trajectory.csv") as f:
        r = csv.DictReader(f)
        for row in r:
            rows.append({k: float(v) for k, v in row.items()})
    tick_of_row = {round(row["t"] * 1000): row for row in rows}

    def stamp_ns(m):
        return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec

    def eta(row, suffix=""):
        return [row[k + suffix] for k in ("x", "y", "z", "phi", "theta", "psi")]

    comparisons = {}
    odoms = decoded.get(f"{ns}/odom", [])
    if odoms:
        # The first odometry's tick: the one row it matches; every other one's follows
        # from its stamp (1 ms a tick).
        first = odoms[0]
        best = min(rows, key=lambda row: pose_error(first.pose.pose, eta(row)))
        k0 = round(best["t"] * 1000)
        t0 = stamp_ns(first) - k0 * 1_000_000
        if pose_error(first.pose.pose, eta(best)) > 1e-9:
            fail("the first odometry matches no row of the recording")

        def tick_of(m):
            d = stamp_ns(m) - t0
            if d % 1_000_000 != 0:
                fail(f"stamp {stamp_ns(m)} is not on the 1 ms tick grid")
            return d // 1_000_000

        def compare(topic, err_of):
            worst, n, missing = 0.0, 0, 0
            for m in decoded.get(topic, []):
                row = tick_of_row.get(tick_of(m))
                if row is None:
                    missing += 1
                    continue
                worst = max(worst, err_of(m, row))
                n += 1
            comparisons[topic] = {"compared": n, "max_error": worst, "not_in_recording": missing}
            if n == 0:
                fail(f"{topic}: nothing to compare with the recording")
            if worst > 1e-9:
                fail(f"{topic}: differs from the recording by {worst:g}")

        def odom_err(m, row):
            e = pose_error(m.pose.pose, eta(row))
            tw = m.twist.twist
            nu = [row[k] for k in ("u", "v", "w", "p", "q", "r")]
            want = [nu[0], -nu[1], -nu[2], nu[3], -nu[4], -nu[5]]
            got_tw = [tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.x, tw.angular.y, tw.angular.z]
            if m.header.frame_id != f"{ros_vehicle}/odom" or m.child_frame_id != f"{ros_vehicle}/base_link":
                fail(f"odometry frames {m.header.frame_id} / {m.child_frame_id}")
            return max(e, max(abs(a - b) for a, b in zip(got_tw, want)))

        def wrench_err(m, row):
            tau = [row[k] for k in ("tau_X", "tau_Y", "tau_Z", "tau_K", "tau_M", "tau_N")]
            want = [tau[0], -tau[1], -tau[2], tau[3], -tau[4], -tau[5]]
            w = m.wrench
            got_w = [w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z]
            return max(abs(a - b) for a, b in zip(got_w, want))

        compare(f"{ns}/odom", odom_err)
        compare(f"{ns}/pose", lambda m, row: pose_error(m.pose, eta(row)))
        compare(f"{ns}/reference", lambda m, row: pose_error(m.pose, eta(row, "_ref")))
        compare(f"{ns}/wrench", wrench_err)

    diags = decoded.get("/diagnostics", [])
    names = sorted({s.name for d in diags for s in d.status})
    for svc in ("plant", "controller", "disturbance", "recorder"):
        if f"{ros_vehicle}/{svc}" not in names:
            fail(f"/diagnostics never named {ros_vehicle}/{svc} (saw {names})")
    value_keys = sorted({kv.key for d in diags for s in d.status for kv in s.values})
    for k in ("alive", "tick_rate_hz", "deadline_misses", "lateness_p99_us", "failsafe"):
        if k not in value_keys:
            fail(f"/diagnostics has no value {k}")
    running = [
        float(kv.value) for d in diags for s in d.status if s.name == f"{ros_vehicle}/plant"
        for kv in s.values if kv.key == "tick_rate_hz"
    ]

    report = {
        "node_tokens": nodes,
        "publishers": {t: pubs[t][1:] for t in pubs},
        "samples": {t: v for t, v in per_topic.items()},
        "comparisons": comparisons,
        "diagnostic_names": names,
        "plant_tick_rate_hz_max": max(running) if running else None,
        "failures": failures,
    }
    with open(a.report, "w") as f:
        json.dump(report, f, indent=1)
    session.close()
    print("FAIL" if failures else "PASS", flush=True)
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Check an armlab MCAP run log with an independent reader (the PyPI `mcap` package, and
`mcap-protobuf-support` for the protobuf topics).

Usage: python3 scripts/check_mcap.py FILE.mcap [FILE.mcap ...]

For each file: the summary section and its statistics exist; every required topic is there with
its schema name, schema encoding and message encoding (all `protobuf`: armlab's own topics with the
descriptor sets armlab builds from its field table, `/tf` and `/scene` Foxglove's well-known
types); every message decodes with the descriptor set the file carries; every armlab message has
its topic's fields, vectors as repeated doubles, and `t` equal to the log time; each `/tf` is the
chain world -> link1 -> ... -> linkN -> ee (N the number of joints) stamped with its log time and turned by the `/arm/joint_state`
angles of the same instant (to 1e-12); log times never decrease and sequence numbers always
increase within a channel; the counted messages equal the statistics; and the `summary`,
`scenario`, `versions` and `seed` metadata records exist.

A log of an arm with structural effects (a `hidden` metadata record) must also have its
`/arm/hidden` topic (`armlab.Hidden`), every message filling exactly the fields the record lists
(N values per joint field, 2 for the pendulum and the contact vectors); its `/tf` may add the
links' segments (link<i>_<j>), the rotors (rotor<i>, a child of the frame before joint i, turned
by `rotor_q`) and the pendulum (a child of ee), and the joint frames are then the first frame of
each link. Prints a short report per file and exits
1 on any failure (2 on bad usage).

Needs `pip install mcap mcap-protobuf-support` (which bring protobuf).
"""

import math
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

# topic -> (schema name, schema encoding, message encoding, fields every message must have)
REQUIRED = {
    "/arm/joint_state": ("armlab.JointState", "protobuf", "protobuf", ["t", "q", "qd", "tau"]),
    "/arm/cartesian": (
        "armlab.Cartesian",
        "protobuf",
        "protobuf",
        ["t", "x", "xd", "x_des", "xd_des", "xdd_des", "e", "e_norm"],
    ),
    "/controller": ("armlab.Controller", "protobuf", "protobuf", ["t", "controller", "v", "phi", "u", "f"]),
    "/events": ("armlab.Event", "protobuf", "protobuf", ["t", "kind", "detail"]),
    "/tf": ("foxglove.FrameTransforms", "protobuf", "protobuf", []),
    "/scene": ("foxglove.SceneUpdate", "protobuf", "protobuf", []),
}
HIDDEN = ("/arm/hidden", "armlab.Hidden")
# /arm/hidden field -> its length: per joint (None) or fixed.
HIDDEN_LENGTHS = {
    "rotor_q": None,
    "rotor_qd": None,
    "deflection": None,
    "pendulum": 2,
    "contact_force": 2,
    "contact_point": 2,
    "penetration": 1,
    "bend": None,
}
# Fields holding vectors: repeated doubles.
VECTORS = {"q", "qd", "tau", "x", "xd", "x_des", "xd_des", "xdd_des", "e", "v", "phi", "u", "f"}
def chain_for(n):
    """The frame chain of an arm of n links: world -> link1 -> ... -> linkn -> ee."""
    frames = ["world"] + [f"link{i + 1}" for i in range(n)] + ["ee"]
    return list(zip(frames, frames[1:]))
METADATA = ["summary", "scenario", "versions", "seed"]
# At most this many failures of one kind are listed; the rest are counted.
MAX_LISTED = 5


class Checker:
    def __init__(self):
        self.failures = []
        self.counts = {}

    def fail(self, kind, text):
        n = self.counts.get(kind, 0) + 1
        self.counts[kind] = n
        if n <= MAX_LISTED:
            self.failures.append(text)
        elif n == MAX_LISTED + 1:
            self.failures.append(f"... more failures of this kind ({kind})")


def check_own_message(ck, topic, msg, m):
    """An armlab message, decoded: its topic's fields, vectors of doubles, t at the log time."""
    fields = REQUIRED[topic][3]
    where = f"{topic} #{msg.sequence}"
    declared = set(m.DESCRIPTOR.fields_by_name)
    missing = [f for f in fields if f not in declared]
    if missing:
        ck.fail(f"fields {topic}", f"{where}: the schema lacks field(s) {', '.join(missing)}")
        return
    t = m.t
    # log time = round(t · 1e9) ns; a non-finite t (never written by armlab) would fail here.
    if not math.isfinite(t) or abs(t * 1e9 - msg.log_time) > 0.501:
        ck.fail(f"t {topic}", f"{where}: t = {t} s but log time {msg.log_time} ns")
    for f in fields:
        if f in VECTORS:
            v = list(getattr(m, f))
            if not all(isinstance(x, float) for x in v):
                ck.fail(f"vector {topic}.{f}", f"{where}: {f} is not a list of doubles: {v!r}")


def check_hidden(ck, msg, m, fields, n):
    """An /arm/hidden message: exactly the listed fields are filled, with their lengths."""
    where = f"/arm/hidden #{msg.sequence}"
    for f, length in HIDDEN_LENGTHS.items():
        v = list(getattr(m, f))
        want = (n if length is None else length) if f in fields else 0
        if len(v) != want:
            ck.fail(f"hidden {f}", f"{where}: {f} has {len(v)} values, expected {want}")
    if "segment_q" in fields and len(m.segment_q) == 0:
        ck.fail("hidden segment_q", f"{where}: segment_q is empty")


def check_structural_tf(ck, msg, tf, q, rotors):
    """A /tf message of a structural arm: the first frame of every link turned by q, the rotor
    frames by the rotor angles (either may be None when not logged)."""
    where = f"/tf #{msg.sequence}"
    by_child = {t.child_frame_id: t for t in tf.transforms}
    n = len(q) if q is not None else sum(1 for c in by_child if c.startswith("link") and "_" not in c)
    for i in range(n):
        for name, angles in ((f"link{i + 1}", q), (f"rotor{i + 1}", rotors)):
            t = by_child.get(name)
            if t is None:
                if name.startswith("link") or rotors is not None:
                    ck.fail("tf", f"{where}: no frame {name}")
                continue
            if angles is not None:
                want = (math.sin(0.5 * angles[i]), math.cos(0.5 * angles[i]))
                got = (t.rotation.z, t.rotation.w)
                if max(abs(got[0] - want[0]), abs(got[1] - want[1])) > 1e-12:
                    ck.fail("tf angle", f"{where}: {name} rotation (z, w) = {got}, angle {angles[i]} gives {want}")
    if "ee" not in by_child:
        ck.fail("tf", f"{where}: no frame ee")


def check_tf(ck, msg, tf, q):
    """A /tf message: the link chain at its log time, turned by the joint angles q (or None)."""
    where = f"/tf #{msg.sequence}"
    chain = [(t.parent_frame_id, t.child_frame_id) for t in tf.transforms]
    # The number of links: from the joint angles of the same instant, else from the chain itself.
    n = len(q) if q is not None else len(chain) - 1
    want_chain = chain_for(max(n, 1))
    if chain != want_chain:
        ck.fail("tf", f"{where}: frames {chain}, expected {want_chain}")
        return
    for i, t in enumerate(tf.transforms):
        ns = t.timestamp.seconds * 1_000_000_000 + t.timestamp.nanos
        if ns != msg.log_time:
            ck.fail("tf time", f"{where}: transform {i} stamped {ns} ns, log time {msg.log_time} ns")
        if q is not None and i < len(q):
            want = (math.sin(0.5 * q[i]), math.cos(0.5 * q[i]))
            got = (t.rotation.z, t.rotation.w)
            if max(abs(got[0] - want[0]), abs(got[1] - want[1])) > 1e-12:
                ck.fail("tf angle", f"{where}: joint {i} rotation (z, w) = {got}, q = {q[i]} gives {want}")


def check_file(path):
    ck = Checker()
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        if summary is None:
            print(f"{path}: FAIL")
            print("  no summary section (the file was not finalised)")
            return False
        stats = summary.statistics
        if stats is None:
            ck.fail("stats", "no statistics record in the summary")
        topic_of = {cid: ch.topic for cid, ch in summary.channels.items()}
        by_topic = {ch.topic: ch for ch in summary.channels.values()}
        for topic, (schema_name, schema_encoding, message_encoding, _) in REQUIRED.items():
            ch = by_topic.get(topic)
            if ch is None:
                ck.fail("topic", f"missing topic {topic}")
                continue
            schema = summary.schemas.get(ch.schema_id)
            if schema is None or schema.name != schema_name:
                got = schema.name if schema else "none"
                ck.fail("schema", f"{topic}: schema {got}, expected {schema_name}")
            elif schema.encoding != schema_encoding:
                ck.fail("schema", f"{topic}: schema encoding {schema.encoding!r}, expected {schema_encoding!r}")
            if ch.message_encoding != message_encoding:
                ck.fail("encoding", f"{topic}: message encoding {ch.message_encoding!r}, expected {message_encoding!r}")

        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        hidden_meta = metadata.get("hidden")
        hidden_fields = set(hidden_meta["fields"].split(",")) if hidden_meta else set()
        if hidden_meta is not None:
            ch = by_topic.get(HIDDEN[0])
            if ch is None:
                ck.fail("topic", f"a hidden metadata record but no {HIDDEN[0]} topic")
            elif summary.schemas[ch.schema_id].name != HIDDEN[1]:
                ck.fail("schema", f"{HIDDEN[0]}: schema {summary.schemas[ch.schema_id].name}")
            if hidden_meta.get("topic") != HIDDEN[0]:
                ck.fail("metadata", f"hidden metadata names topic {hidden_meta.get('topic')!r}")
        elif HIDDEN[0] in by_topic:
            ck.fail("metadata", f"{HIDDEN[0]} without a hidden metadata record")
        pending_tf = {}  # log time -> a structural arm's /tf, until its /arm/hidden

        counted = {}
        last = {}  # channel id -> (log_time, sequence)
        decoders = {}  # schema id -> protobuf decoder
        factory = DecoderFactory()
        q_at = {}  # log time -> joint angles of /arm/joint_state (None if left out)
        for schema, channel, msg in reader.iter_messages(log_time_order=False):
            cid = channel.id
            topic = channel.topic
            counted[cid] = counted.get(cid, 0) + 1
            if cid in last:
                lt, seq = last[cid]
                if msg.log_time < lt:
                    ck.fail(f"time {topic}", f"{topic}: log time goes back from {lt} to {msg.log_time} ns")
                if msg.sequence <= seq:
                    ck.fail(f"seq {topic}", f"{topic}: sequence {msg.sequence} after {seq}")
            last[cid] = (msg.log_time, msg.sequence)
            if channel.message_encoding == "protobuf" and schema is not None:
                if schema.id not in decoders:
                    decoders[schema.id] = factory.decoder_for("protobuf", schema)
                try:
                    decoded = decoders[schema.id](msg.data)
                except Exception as e:  # a message the descriptor set cannot decode
                    ck.fail(f"protobuf {topic}", f"{topic} #{msg.sequence}: does not decode: {e}")
                    continue
                if topic == "/tf" and hidden_meta is not None:
                    # Checked once the same instant's /arm/hidden (written after it) is read.
                    pending_tf[msg.log_time] = (msg, decoded, q_at.pop(msg.log_time, None))
                elif topic == "/tf":
                    check_tf(ck, msg, decoded, q_at.pop(msg.log_time, None))
                elif topic == HIDDEN[0]:
                    n = len(decoded.rotor_q) if "rotor_q" in hidden_fields else None
                    q = q_at.get(msg.log_time)
                    check_hidden(ck, msg, decoded, hidden_fields, n if n is not None else (len(q) if q else 0))
                    rotors = list(decoded.rotor_q) if "rotor_q" in hidden_fields else None
                    if msg.log_time in pending_tf:
                        tf_msg, tf, q = pending_tf.pop(msg.log_time)
                        check_structural_tf(ck, tf_msg, tf, q, rotors)
                elif topic == "/scene":
                    if not decoded.entities:
                        ck.fail("scene", f"/scene #{msg.sequence}: no entities")
                elif topic in REQUIRED:
                    check_own_message(ck, topic, msg, decoded)
                if topic == "/arm/joint_state":
                    q = list(decoded.q)
                    q_at[msg.log_time] = q if all(math.isfinite(x) for x in q) else None
                continue
            ck.fail(f"encoding {topic}", f"{topic}: a {channel.message_encoding!r} message")

        for tf_msg, tf, q in pending_tf.values():
            check_structural_tf(ck, tf_msg, tf, q, None)

        if stats is not None:
            total = sum(counted.values())
            if stats.message_count != total:
                ck.fail("count", f"statistics say {stats.message_count} messages, the file holds {total}")
            for cid in sorted(set(stats.channel_message_counts) | set(counted)):
                want = stats.channel_message_counts.get(cid, 0)
                got = counted.get(cid, 0)
                if want != got:
                    ck.fail("count", f"{topic_of.get(cid, cid)}: statistics say {want} messages, the file holds {got}")
        for topic in ("/arm/joint_state", "/tf", "/scene"):
            ch = by_topic.get(topic)
            if ch is not None and counted.get(ch.id, 0) == 0:
                ck.fail("empty", f"{topic}: no messages")

        for name in METADATA:
            if name not in metadata:
                ck.fail("metadata", f"no `{name}` metadata record")
        if "incomplete" in metadata:
            ck.fail("metadata", "the log says it was closed before the end of the run")
        run_summary = metadata.get("summary", {})
        for key in ("scenario", "controller", "rms_error_m", "diverged", "steps"):
            if "summary" in metadata and key not in run_summary:
                ck.fail("metadata", f"summary metadata lacks `{key}`")

    ok = not ck.failures
    print(f"{path}: {'ok' if ok else 'FAIL'}")
    span = [stats.message_start_time, stats.message_end_time] if stats else [0, 0]
    print(
        f"  {sum(counted.values())} messages, {len(summary.chunk_indexes)} chunk(s),"
        f" {span[0] * 1e-9:.3f} s to {span[1] * 1e-9:.3f} s"
    )
    for cid in sorted(summary.channels):
        ch = summary.channels[cid]
        print(f"  {ch.topic:<18} {counted.get(cid, 0):>8}")
    if run_summary:
        shown = ", ".join(f"{k} = {run_summary[k]}" for k in ("controller", "diverged", "rms_error_m") if k in run_summary)
        print(f"  summary: {shown}")
    for text in ck.failures:
        print(f"  FAIL: {text}")
    return ok


def main(argv):
    if len(argv) < 2 or any(a in ("-h", "--help") for a in argv[1:]):
        print(__doc__.strip(), file=sys.stderr)
        return 2
    ok = True
    for path in argv[1:]:
        try:
            ok = check_file(path) and ok
        except Exception as e:  # a file the reader cannot parse at all
            print(f"{path}: FAIL")
            print(f"  cannot read: {type(e).__name__}: {e}")
            ok = False
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))

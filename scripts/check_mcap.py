#!/usr/bin/env python3
"""Check an armlab MCAP run log with an independent reader (the PyPI `mcap` package).

Usage: python3 scripts/check_mcap.py FILE.mcap [FILE.mcap ...]

For each file: the summary section and its statistics exist; every required topic is there with
its schema name, `jsonschema` schema encoding and `json` message encoding; every message decodes
as a JSON object carrying its topic's fields; `t` matches the message log time; log times never
decrease and sequence numbers always increase within a channel; the counted messages equal the
statistics; and the `summary`, `scenario`, `versions` and `seed` metadata records exist.
Prints a short report per file and exits 1 on any failure (2 on bad usage).

Needs `pip install mcap` (which brings zstandard for the zstd chunks).
"""

import json
import sys

from mcap.reader import make_reader

# topic -> (schema name, fields every message must have)
REQUIRED = {
    "/arm/joint_state": ("armlab.JointState", ["t", "q", "qd", "tau"]),
    "/arm/cartesian": ("armlab.Cartesian", ["t", "x", "xd", "x_des", "xd_des", "xdd_des", "e", "e_norm"]),
    "/controller": ("armlab.Controller", ["t", "scheme", "v", "phi", "u", "f"]),
    "/events": ("armlab.Event", ["t", "kind", "detail"]),
    "/tf": ("foxglove.FrameTransforms", ["transforms"]),
    "/scene": ("foxglove.SceneUpdate", ["entities"]),
}
# Fields holding vectors: JSON arrays of numbers (null for a non-finite value).
VECTORS = {"q", "qd", "tau", "x", "xd", "x_des", "xd_des", "xdd_des", "e", "v", "phi", "u", "f"}
TF_FIELDS = ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"]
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


def is_number(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def check_message(ck, topic, msg, obj):
    fields = REQUIRED[topic][1]
    where = f"{topic} #{msg.sequence}"
    missing = [f for f in fields if f not in obj]
    if missing:
        ck.fail(f"fields {topic}", f"{where}: missing field(s) {', '.join(missing)}")
        return
    if "t" in fields:
        t = obj["t"]
        if not is_number(t):
            ck.fail(f"t {topic}", f"{where}: t is not a number: {t!r}")
        elif abs(t * 1e9 - msg.log_time) > 0.501:  # log time = round(t · 1e9) ns
            ck.fail(f"t {topic}", f"{where}: t = {t} s but log time {msg.log_time} ns")
    for f in fields:
        if f in VECTORS:
            v = obj[f]
            if not (isinstance(v, list) and all(x is None or is_number(x) for x in v)):
                ck.fail(f"vector {topic}.{f}", f"{where}: {f} is not an array of numbers: {v!r}")
    if topic == "/tf":
        transforms = obj["transforms"]
        if not isinstance(transforms, list) or not transforms:
            ck.fail("tf", f"{where}: transforms is empty or not a list")
            return
        for tr in transforms:
            lacking = [f for f in TF_FIELDS if f not in tr]
            if lacking:
                ck.fail("tf", f"{where}: a transform lacks {', '.join(lacking)}")
    if topic == "/scene" and not obj["entities"]:
        ck.fail("scene", f"{where}: no entities")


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
        for topic, (schema_name, _) in REQUIRED.items():
            ch = by_topic.get(topic)
            if ch is None:
                ck.fail("topic", f"missing topic {topic}")
                continue
            schema = summary.schemas.get(ch.schema_id)
            if schema is None or schema.name != schema_name:
                got = schema.name if schema else "none"
                ck.fail("schema", f"{topic}: schema {got}, expected {schema_name}")
            elif schema.encoding != "jsonschema":
                ck.fail("schema", f"{topic}: schema encoding {schema.encoding!r}, expected 'jsonschema'")
            else:
                try:
                    json.loads(schema.data)
                except ValueError as e:
                    ck.fail("schema", f"{topic}: schema is not valid JSON: {e}")
            if ch.message_encoding != "json":
                ck.fail("encoding", f"{topic}: message encoding {ch.message_encoding!r}, expected 'json'")

        counted = {}
        last = {}  # channel id -> (log_time, sequence)
        first_time = {}
        for _schema, channel, msg in reader.iter_messages(log_time_order=False):
            cid = channel.id
            counted[cid] = counted.get(cid, 0) + 1
            first_time.setdefault(cid, msg.log_time)
            if cid in last:
                lt, seq = last[cid]
                if msg.log_time < lt:
                    ck.fail(f"time {channel.topic}", f"{channel.topic}: log time goes back from {lt} to {msg.log_time} ns")
                if msg.sequence <= seq:
                    ck.fail(f"seq {channel.topic}", f"{channel.topic}: sequence {msg.sequence} after {seq}")
            last[cid] = (msg.log_time, msg.sequence)
            if channel.message_encoding != "json":
                continue
            try:
                obj = json.loads(msg.data)
            except ValueError as e:
                ck.fail(f"json {channel.topic}", f"{channel.topic} #{msg.sequence}: not valid JSON: {e}")
                continue
            if not isinstance(obj, dict):
                ck.fail(f"json {channel.topic}", f"{channel.topic} #{msg.sequence}: not a JSON object")
                continue
            if channel.topic in REQUIRED:
                check_message(ck, channel.topic, msg, obj)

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

        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        for name in METADATA:
            if name not in metadata:
                ck.fail("metadata", f"no `{name}` metadata record")
        if "incomplete" in metadata:
            ck.fail("metadata", "the log says it was closed before the end of the run")
        run_summary = metadata.get("summary", {})
        for key in ("scenario", "scheme", "rms_error_m", "diverged", "steps"):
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
        shown = ", ".join(f"{k} = {run_summary[k]}" for k in ("scheme", "diverged", "rms_error_m") if k in run_summary)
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

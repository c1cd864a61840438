"""A TensorBoard event-file reader written from the format's specification,
independent of ethead's writer and of TensorFlow / protobuf libraries:

- TFRecord framing (tensorflow/core/lib/io/record_writer.cc): uint64 length,
  uint32 masked CRC-32C of those 8 bytes, the data, uint32 masked CRC-32C of
  the data; little-endian; mask(c) = ((c >> 15) | (c << 17)) + 0xa282ead8.
- CRC-32C: Castagnoli, reflected polynomial 0x82F63B78, computed bit by bit.
- Event (tensorflow/core/util/event.proto): wall_time = 1 (double), step = 2
  (int64), file_version = 3 (string), summary = 5 (Summary), session_log = 7
  (SessionLog: status = 1, START = 1). Summary: repeated Value value = 1;
  Value: tag = 1 (string), simple_value = 2 (float).

read_folder(path) applies TensorBoard's orphan purge (event_accumulator:
a SessionLog START at step s drops what was read before at step >= s), the
files in name order, and returns {tag: [(step, value), ...]}.

As a script: tfevents_reader.py <folder> prints that as JSON.
"""
import glob
import json
import os
import struct
import sys


def crc32c(data):
    crc = 0xFFFFFFFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ 0x82F63B78 if crc & 1 else crc >> 1
    return crc ^ 0xFFFFFFFF


def masked(data):
    c = crc32c(data)
    return ((((c >> 15) | (c << 17)) & 0xFFFFFFFF) + 0xA282EAD8) & 0xFFFFFFFF


def records(path):
    """The records of one file; a cut last record (a killed writer) ends it."""
    blob = open(path, "rb").read()
    i = 0
    while i < len(blob):
        if i + 12 > len(blob):
            return
        head = blob[i:i + 8]
        (n,) = struct.unpack("<Q", head)
        (head_crc,) = struct.unpack("<I", blob[i + 8:i + 12])
        assert head_crc == masked(head), f"{path}: bad length CRC at byte {i}"
        if i + 12 + n + 4 > len(blob):
            return
        data = blob[i + 12:i + 12 + n]
        (data_crc,) = struct.unpack("<I", blob[i + 12 + n:i + 16 + n])
        assert data_crc == masked(data), f"{path}: bad data CRC at byte {i}"
        yield data
        i += 16 + n


def varint(b, i):
    v = shift = 0
    while True:
        x = b[i]
        i += 1
        v |= (x & 0x7F) << shift
        shift += 7
        if not x & 0x80:
            return v, i


def fields(b):
    """(field number, wire type, value) of one message."""
    i = 0
    while i < len(b):
        key, i = varint(b, i)
        f, w = key >> 3, key & 7
        if w == 0:
            v, i = varint(b, i)
        elif w == 1:
            v = b[i:i + 8]
            i += 8
        elif w == 5:
            v = b[i:i + 4]
            i += 4
        elif w == 2:
            n, i = varint(b, i)
            v = b[i:i + n]
            i += n
        else:
            raise AssertionError(f"unsupported wire type {w}")
        yield f, w, v


def event(data):
    e = {"step": 0, "values": []}
    for f, w, v in fields(data):
        if f == 1 and w == 1:
            e["wall_time"] = struct.unpack("<d", v)[0]
        elif f == 2 and w == 0:
            e["step"] = v - (1 << 64) if v >= 1 << 63 else v
        elif f == 3 and w == 2:
            e["file_version"] = v.decode()
        elif f == 5 and w == 2:
            for sf, sw, sv in fields(v):
                assert sf == 1 and sw == 2, "Summary holds only values"
                tag, value = None, None
                for vf, vw, vv in fields(sv):
                    if vf == 1 and vw == 2:
                        tag = vv.decode()
                    elif vf == 2 and vw == 5:
                        value = struct.unpack("<f", vv)[0]
                e["values"].append((tag, value))
        elif f == 7 and w == 2:
            e["session_log"] = dict((lf, lv) for lf, _, lv in fields(v)).get(1, 0)
    return e


def read_folder(path):
    files = sorted(glob.glob(os.path.join(path, "events.out.tfevents.*")))
    assert files, f"{path}: no event file"
    scalars = {}
    for p in files:
        first = True
        for data in records(p):
            e = event(data)
            if first:
                assert e.get("file_version") == "brain.Event:2", f"{p}: first event {e}"
                assert e["wall_time"] > 1.6e9, f"{p}: wall_time {e['wall_time']}"
                first = False
                continue
            if e.get("session_log") == 1:  # START: drop the orphans
                for tag in scalars:
                    scalars[tag] = [(s, v) for s, v in scalars[tag] if s < e["step"]]
            for tag, value in e["values"]:
                scalars.setdefault(tag, []).append((e["step"], value))
    return scalars


if __name__ == "__main__":
    print(json.dumps(read_folder(sys.argv[1]), sort_keys=True))

#!/usr/bin/env python3
"""Writes a copy of a PX4 ULog file that keeps only some topics.

usage: trim_ulog.py IN.ulg OUT.ulg TOPIC [TOPIC...]

Every message is copied byte for byte: the 16-byte header, the flag bits, every format,
information and parameter message (F, I, M, P, Q), dropouts (O), and the subscriptions (A, R) and
data (D) of the named topics; the other topics' subscriptions and data, log strings and syncs are
left out. After writing, it reads both files again and checks that the kept messages are the
original's, in order, and that each kept topic has as many data messages as in the original (the
check the project's own trimmed test logs were made with: tests/data/px4/SOURCE.md).
"""
import struct
import sys

KEEP_ALWAYS = set(b"BFIMPQO")


def messages(data):
    """(offset, type, raw bytes) of every message after the header."""
    at = 16
    while at + 3 <= len(data):
        size, typ = struct.unpack_from("<HB", data, at)
        if at + 3 + size > len(data):
            break
        yield at, typ, data[at:at + 3 + size]
        at += 3 + size


def trim(data, topics):
    ids = {}  # msg_id -> topic, of the kept topics
    out = [data[:16]]
    for _, typ, raw in messages(data):
        body = raw[3:]
        if typ in KEEP_ALWAYS:
            out.append(raw)
        elif typ == ord("A"):
            msg_id = struct.unpack_from("<H", body, 1)[0]
            name = body[3:].decode("ascii", "replace")
            if name in topics:
                ids[msg_id] = name
                out.append(raw)
        elif typ == ord("R"):
            if struct.unpack_from("<H", body, 0)[0] in ids:
                out.append(raw)
        elif typ == ord("D"):
            if struct.unpack_from("<H", body, 0)[0] in ids:
                out.append(raw)
    return b"".join(out)


def data_counts(data, topics):
    ids, counts = {}, {t: 0 for t in topics}
    kept = []
    for _, typ, raw in messages(data):
        body = raw[3:]
        if typ == ord("A"):
            name = body[3:].decode("ascii", "replace")
            if name in topics:
                ids[struct.unpack_from("<H", body, 1)[0]] = name
        if typ == ord("D") and struct.unpack_from("<H", body, 0)[0] in ids:
            counts[ids[struct.unpack_from("<H", body, 0)[0]]] += 1
        if typ in KEEP_ALWAYS or (typ in b"ARD" and (typ != ord("A") or body[3:].decode(
                "ascii", "replace") in topics) and (typ == ord("A") or struct.unpack_from(
                    "<H", body, 0)[0] in ids)):
            kept.append(raw)
    return counts, kept


def main():
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    src, dst, topics = sys.argv[1], sys.argv[2], set(sys.argv[3:])
    data = open(src, "rb").read()
    if data[:7] != b"ULog\x01\x12\x35":
        sys.exit(f"{src}: not a ULog file")
    out = trim(data, topics)
    open(dst, "wb").write(out)
    # Check what was written against the original.
    written = open(dst, "rb").read()
    c_in, kept_in = data_counts(data, topics)
    c_out, kept_out = data_counts(written, topics)
    if written[:16] != data[:16] or kept_in != kept_out or c_in != c_out:
        sys.exit(f"{dst}: the trimmed file does not hold the original's messages")
    print(f"{dst}: {len(written)} bytes (of {len(data)}); data messages kept: {c_out}")


if __name__ == "__main__":
    main()

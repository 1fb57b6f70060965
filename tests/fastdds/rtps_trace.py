"""Summarises the RTPS traffic of a loopback capture (`tcpdump -i lo -w F.pcap udp`).

A diagnostic for the fragmentation and reliable repair between RustDDS and other DDS
implementations (see vendor/README.md), with no dependency beyond Python's standard
library: per direction (vendor -> vendor, by the RTPS header's vendor id), the count of
each submessage kind, the DATA_FRAG fragments sent (first sends and repeats), the
NACK_FRAG requests, and a timeline of the repair.

Usage: python3 rtps_trace.py CAPTURE.pcap [--timeline N]
"""

import struct
import sys
from collections import Counter, defaultdict

VENDORS = {0x0101: "Connext", 0x010F: "FastDDS", 0x0110: "Cyclone", 0x0112: "RustDDS"}
KINDS = {
    0x01: "PAD", 0x06: "ACKNACK", 0x07: "HEARTBEAT", 0x08: "GAP", 0x09: "INFO_TS",
    0x0C: "INFO_SRC", 0x0D: "INFO_REPLY_IP4", 0x0E: "INFO_DST", 0x0F: "INFO_REPLY",
    0x12: "NACK_FRAG", 0x13: "HEARTBEAT_FRAG", 0x15: "DATA", 0x16: "DATA_FRAG",
}


def packets(path):
    with open(path, "rb") as f:
        header = f.read(24)
        magic = struct.unpack("<I", header[:4])[0]
        endian = "<" if magic in (0xA1B2C3D4, 0xA1B23C4D) else ">"
        nano = magic in (0xA1B23C4D, 0x4D3CB2A1)
        linktype = struct.unpack(endian + "I", header[20:24])[0]
        while True:
            rec = f.read(16)
            if len(rec) < 16:
                return
            sec, frac, incl, _orig = struct.unpack(endian + "IIII", rec)
            data = f.read(incl)
            t = sec + frac * (1e-9 if nano else 1e-6)
            # Ethernet (1) or Linux cooked (113) framing, then IPv4 + UDP.
            off = 14 if linktype == 1 else 16 if linktype == 113 else 0
            ip = data[off:]
            if len(ip) < 28 or ip[0] >> 4 != 4 or ip[9] != 17:
                continue
            ihl = (ip[0] & 15) * 4
            sport, dport = struct.unpack(">HH", ip[ihl : ihl + 4])
            yield t, sport, dport, ip[ihl + 8 :]


def submessages(rtps):
    pos = 20
    while pos + 4 <= len(rtps):
        kind, flags = rtps[pos], rtps[pos + 1]
        e = "<" if flags & 1 else ">"
        length = struct.unpack(e + "H", rtps[pos + 2 : pos + 4])[0]
        body = rtps[pos + 4 : pos + 4 + length] if length else rtps[pos + 4 :]
        yield kind, flags, e, body
        if length == 0:
            return
        pos += 4 + length


def sn(e, b):
    high, low = struct.unpack(e + "iI", b)
    return (high << 32) | low


def main():
    path = sys.argv[1]
    timeline = int(sys.argv[sys.argv.index("--timeline") + 1]) if "--timeline" in sys.argv else 0
    kinds = defaultdict(Counter)
    frag_sends = defaultdict(Counter)  # (direction, writer sn) -> fragment -> times sent
    frag_bytes = Counter()
    nackfrags = defaultdict(list)
    datagrams = Counter()
    t0 = None
    events = []
    for t, sport, dport, udp in packets(path):
        if udp[:4] != b"RTPS":
            continue
        t0 = t if t0 is None else t0
        vendor = VENDORS.get(struct.unpack(">H", udp[6:8])[0], hex(struct.unpack(">H", udp[6:8])[0]))
        direction = f"{vendor}:{sport} -> :{dport}"
        datagrams[direction] += 1
        for kind, flags, e, body in submessages(udp):
            name = KINDS.get(kind, hex(kind))
            kinds[direction][name] += 1
            if name == "DATA_FRAG" and len(body) >= 36:
                writer_sn = sn(e, body[12:20])
                start, count, size, sample = struct.unpack(e + "IHHI", body[20:32])
                for f in range(start, start + count):
                    frag_sends[(direction, writer_sn)][f] += 1
                frag_bytes[direction] += count * size
                events.append((t - t0, direction, f"DATA_FRAG sn {writer_sn} frags {start}..{start + count - 1} of {(sample + size - 1) // size} ({size} B each)"))
            elif name == "NACK_FRAG":
                writer_sn = sn(e, body[8:16])
                base, nbits = struct.unpack(e + "II", body[16:24])
                words = (nbits + 31) // 32
                bitmap = struct.unpack(e + "I" * words, body[24 : 24 + 4 * words])
                missing = [base + i for i in range(nbits) if bitmap[i // 32] >> (31 - i % 32) & 1]
                nackfrags[direction].append((t - t0, writer_sn, missing))
                events.append((t - t0, direction, f"NACK_FRAG sn {writer_sn} missing {len(missing)} frags from {base}"))
            elif name == "ACKNACK":
                base = sn(e, body[8:16])
                nbits = struct.unpack(e + "I", body[16:20])[0]
                events.append((t - t0, direction, f"ACKNACK base {base} bits {nbits}"))
            elif name == "HEARTBEAT":
                events.append((t - t0, direction, f"HEARTBEAT {sn(e, body[8:16])}..{sn(e, body[16:24])}"))
    for direction in sorted(kinds):
        if datagrams[direction] < 20:  # discovery chatter
            continue
        print(f"{direction}: {datagrams[direction]} datagrams, " + ", ".join(f"{k} {n}" for k, n in sorted(kinds[direction].items())))
        if frag_bytes[direction]:
            print(f"    DATA_FRAG payload {frag_bytes[direction] / 1e3:.1f} kB")
    for (direction, writer_sn), sends in sorted(frag_sends.items()):
        repeats = sum(n - 1 for n in sends.values())
        print(f"{direction} sn {writer_sn}: {len(sends)} distinct fragments, {repeats} repeated sends")
    for direction, reqs in nackfrags.items():
        total = sum(len(m) for _, _, m in reqs)
        print(f"{direction}: {len(reqs)} NACK_FRAGs requesting {total} fragments in all, "
              f"the first at {reqs[0][0] * 1e3:.1f} ms, the last at {reqs[-1][0] * 1e3:.1f} ms")
    for t, direction, what in events[:timeline]:
        print(f"{t * 1e3:9.3f} ms  {direction:32s} {what}")


if __name__ == "__main__":
    main()

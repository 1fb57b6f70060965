"""The reliable protocol on user (non-builtin) endpoints in a loopback capture
(`tcpdump -i lo -w F.pcap udp`): every DATA, HEARTBEAT, ACKNACK and GAP whose writer is a
user entity, in time order, with the sender's vendor, the writer entity and, for
ACKNACKs, the bitmap base and number of bits (vendor/README.md: the preemptive ACKNACK
to Fast DDS writers). Standard library only; the parser is rtps_trace.py's.

Usage: python3 rtps_user_timeline.py CAPTURE.pcap [--writer-vendor FastDDS]
"""

import struct
import sys

from rtps_trace import KINDS, VENDORS, packets, sn, submessages


def main():
    path = sys.argv[1]
    t0 = None
    for t, sport, dport, udp in packets(path):
        if udp[:4] != b"RTPS":
            continue
        t0 = t if t0 is None else t0
        vendor = VENDORS.get(struct.unpack(">H", udp[6:8])[0], "?")
        for kind, flags, e, body in submessages(udp):
            name = KINDS.get(kind, hex(kind))
            if name == "DATA":
                writer = body[8:12]
                what = f"DATA sn {sn(e, body[12:20])}"
            elif name in ("HEARTBEAT", "GAP"):
                writer = body[4:8]
                what = f"{name} {sn(e, body[8:16])}..{sn(e, body[16:24])}"
            elif name == "ACKNACK":
                writer = body[4:8]
                base = sn(e, body[8:16])
                nbits = struct.unpack(e + "I", body[16:20])[0]
                final = "F" if flags & 2 else "-"
                what = f"ACKNACK base {base} bits {nbits} final {final}"
            else:
                continue
            if writer[3] & 0xC0:  # builtin entity kinds
                continue
            print(f"{(t - t0) * 1e3:10.3f} ms  {vendor:8s} :{sport:<5d} -> :{dport:<5d} writer {writer.hex()}  {what}")


if __name__ == "__main__":
    main()

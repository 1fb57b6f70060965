"""A Cyclone DDS trajectory listener for the delivery bench (benches/dds_delivery.rs).

Subscribes to /centroidal/trajectory with the node's QoS (the types of dds_peer.py)
and prints, for every sample, "RECV <plan_id> <unix ns when the reader had it>
<knots>": the time is taken in the on_data_available listener, before the sample is
decoded, so that it measures the transport and not Python's deserialization. Prints
"MATCHED n" when the number of matched writers changes. Ends when standard input
closes. With CENTROIDAL_LISTEN_DUMP=DIR, each sample is also written, serialized again
from the decoded value, to DIR/<plan_id>.cdr before its RECV line.

Usage: dds_listen.py   (domain from ROS_DOMAIN_ID)
"""

import os
import sys
import threading
import time

from dds_peer import CentroidalTrajectory  # also sets the loopback CYCLONEDDS_URI
from cyclonedds.core import Listener, Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

lock = threading.Lock()
DUMP_DIR = os.environ.get("CENTROIDAL_LISTEN_DUMP", "")


def say(line):
    with lock:
        sys.stdout.write(line + "\n")
        sys.stdout.flush()


def on_data_available(reader):
    now = time.time_ns()
    for sample in reader.take(N=16):
        if isinstance(sample, CentroidalTrajectory):  # not an InvalidSample (dispose, unregister)
            if DUMP_DIR:
                # Serialized again from the decoded value (XCDR1, as sent), for
                # tests/node_fastdds.rs to compare with what was published.
                with open(os.path.join(DUMP_DIR, sample.plan_id + ".cdr"), "wb") as f:
                    f.write(sample.serialize(use_version_2=False))
            say(f"RECV {sample.plan_id} {now} {len(sample.knots)}")


def on_subscription_matched(reader, status):
    say(f"MATCHED {status.current_count}")


def main():
    dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    qos = Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)),
        Policy.Durability.TransientLocal,
        Policy.History.KeepLast(10),
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )
    listener = Listener(on_data_available=on_data_available, on_subscription_matched=on_subscription_matched)
    topic = Topic(dp, "rt/centroidal/trajectory", CentroidalTrajectory)
    reader = DataReader(dp, topic, qos=qos, listener=listener)
    for _ in sys.stdin:
        pass
    del reader


if __name__ == "__main__":
    main()

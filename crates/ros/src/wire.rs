//! Received samples as the bytes that came off the wire, so that recordings hold what
//! a peer sent (not a re-encoding of what we decoded), and the node's readers with a
//! bounded DDS cache.
//!
//! ros2-client's subscriptions only hand out deserialized values. A RustDDS reader made
//! directly on the participant (`create_simple_datareader_no_key` with a pass-through
//! deserializer adapter) would give the bytes, but such readers are not announced in
//! `ros_discovery_info`, so `ros2 node info` and rqt_graph would no longer show the
//! node's subscriptions. Instead the subscription's value type is [`WireBytes`], whose
//! `Deserialize` asks the CDR deserializer for an unbounded tuple of bytes: CDR reads a
//! `u8` as one byte with no alignment and a tuple with no length prefix, so this takes
//! the whole body unchanged. The encapsulation header RustDDS strips is restored from
//! the byte order the body decodes in (CDR_LE, which every ROS 2 RMW on x86 and ARM
//! writes, else CDR_BE); its options bytes are not delivered and are written 00 00.

use centroidal_msgs::cdr::{self, CdrError};
use ros2_client::dds::rustdds::{self, policy, QosPolicies, QosPolicyBuilder, TopicKind};
use ros2_client::{Context, MessageTypeName, QosProfile};
use serde::de::{DeserializeOwned, Deserializer, SeqAccess, Visitor};
use serde::Deserialize;

/// The CDR body of one received sample, byte for byte.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct WireBytes(pub Vec<u8>);

impl<'de> Deserialize<'de> for WireBytes {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Bytes;
        impl<'de> Visitor<'de> for Bytes {
            type Value = WireBytes;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("the bytes of a CDR body")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<WireBytes, A::Error> {
                let mut bytes = Vec::new();
                // The end of the input is the only error a u8 read can meet.
                while let Ok(Some(b)) = seq.next_element::<u8>() {
                    bytes.push(b);
                }
                Ok(WireBytes(bytes))
            }
        }
        deserializer.deserialize_tuple(usize::MAX, Bytes)
    }
}

const CDR_BE_HEADER: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

/// A received sample: the full ROS 2 payload (encapsulation header + body, as rosbag2
/// records it) and the message decoded from it.
pub struct Received<T> {
    pub payload: Vec<u8>,
    pub message: Result<T, CdrError>,
}

/// Decodes a received body as `T`, in the byte order it decodes in.
pub fn decode<T: DeserializeOwned>(body: WireBytes) -> Received<T> {
    let mut payload = Vec::with_capacity(body.0.len() + 4);
    payload.extend_from_slice(&cdr::CDR_LE_HEADER);
    payload.extend_from_slice(&body.0);
    let little = cdr::from_cdr::<T>(&payload);
    if little.is_ok() {
        return Received {
            payload,
            message: little,
        };
    }
    payload[..4].copy_from_slice(&CDR_BE_HEADER);
    match cdr::from_cdr::<T>(&payload) {
        Ok(message) => Received {
            payload,
            message: Ok(message),
        },
        Err(_) => {
            // Neither: record it as little endian, as it most likely was sent.
            payload[..4].copy_from_slice(&cdr::CDR_LE_HEADER);
            Received {
                payload,
                message: little,
            }
        }
    }
}

/// Samples kept per input topic in the participant's cache. RustDDS keeps 64 per topic
/// unless the topic's QoS says otherwise, whatever the reader's keep-last depth, so a
/// peer sending 64 plans of 100,000 phases (2 MB each) would hold 128 MB in it; the
/// node only ever needs the newest (plus one arriving while it is taken).
pub const MAX_CACHED_SAMPLES: i32 = 2;

/// An input topic of the node, created on the participant with `qos` plus a resource
/// limit of [`MAX_CACHED_SAMPLES`] (ros2-client's QoS profile cannot express one). A
/// subscription made from it with `Node::create_subscription` inherits the limit and
/// is still announced as the node's.
pub fn bounded_topic(
    context: &Context,
    name: &str,
    type_name: &MessageTypeName,
    qos: &QosProfile,
) -> Result<rustdds::Topic, String> {
    let limits = QosPolicyBuilder::new()
        .resource_limits(policy::ResourceLimits {
            max_samples: MAX_CACHED_SAMPLES,
            max_instances: 1,
            max_samples_per_instance: MAX_CACHED_SAMPLES,
        })
        .build();
    let qos = QosPolicies::from(qos).modify_by(&limits);
    context
        .domain_participant()
        .create_topic(
            // The DDS name of an absolute ROS topic name (ros2-client's `rt` prefix).
            format!("rt{name}"),
            type_name.dds_msg_type(),
            &qos,
            TopicKind::NoKey,
        )
        .map_err(|e| format!("cannot create the topic {name}: {e:?}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use centroidal_msgs::messages as msg;

    #[test]
    fn the_body_comes_back_byte_for_byte_in_either_byte_order() {
        let mut state = msg::CentroidalState::default();
        state.header.frame_id = "world".into();
        state.com.z = 0.9;
        let payload = cdr::to_cdr(&state);
        // What RustDDS hands the deserializer: the body, the header stripped.
        let (bytes, _) =
            cdr_encoding::from_bytes::<WireBytes, byteorder::LittleEndian>(&payload[4..]).unwrap();
        assert_eq!(bytes.0, payload[4..]);
        let got = decode::<msg::CentroidalState>(bytes);
        assert_eq!(got.payload, payload);
        assert_eq!(got.message.unwrap(), state);
        // A big-endian body: decoded, and recorded with the CDR_BE header.
        let mut body = Vec::new();
        cdr_encoding::to_writer::<_, byteorder::BigEndian, _>(&mut body, &state).unwrap();
        let got = decode::<msg::CentroidalState>(WireBytes(body.clone()));
        assert_eq!(got.message.unwrap(), state);
        assert_eq!(got.payload[..4], CDR_BE_HEADER);
        assert_eq!(got.payload[4..], body);
        // Garbage: kept as it came, with the error.
        let got = decode::<msg::CentroidalState>(WireBytes(vec![1, 2, 3]));
        assert!(got.message.is_err());
        assert_eq!(got.payload, [0, 1, 0, 0, 1, 2, 3]);
    }
}

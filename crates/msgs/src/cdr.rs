//! The ROS 2 wire format of the messages: a 4-byte encapsulation header followed by a
//! plain (XCDR1) CDR body, exactly what rclpy puts on DDS and rosbag2 puts into MCAP.
//!
//! The body is written and read by `cdr-encoding`, the serializer RustDDS itself uses
//! (the same version RustDDS depends on; it re-exports it as `rustdds::cdr_encoding`), so
//! the bytes here are the bytes the node publishes, without this crate knowing about DDS. Field order and types come from the serde
//! mirrors in [`super::messages`].
//!
//! Decoding untrusted bytes never panics and allocates at most a constant factor of
//! the input: `cdr-encoding` checks every length prefix against the remaining input
//! before taking bytes, and gives serde no size hint, so a sequence length of
//! 0xFFFFFFFF in a 20-byte payload fails with end-of-input instead of reserving
//! memory for four billion elements.

use byteorder::{BigEndian, LittleEndian};
use cdr_encoding as cdr_body;
use serde::{de::DeserializeOwned, Serialize};

/// Encapsulation header of a little-endian CDR payload (representation CDR_LE,
/// options 0): what RustDDS, rclpy on x86/ARM and rosbag2 write.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Representation identifiers of the encapsulation header (first two bytes).
const CDR_BE: [u8; 2] = [0x00, 0x00];
const CDR_LE: [u8; 2] = [0x00, 0x01];

/// At most this many bytes may follow the body: DDS implementations pad the payload
/// to a multiple of 4 (XTypes 7.6.3.1.2, announced in the options bytes). Anything
/// longer means the bytes are of another type. rosbags applies the same rule.
const MAX_TRAILING_PADDING: usize = 3;

/// Why a payload could not be decoded.
#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    #[error("CDR payload of {0} bytes is shorter than the 4-byte encapsulation header")]
    MissingHeader(usize),
    #[error(
        "unsupported CDR representation {0:02x?} (only CDR_BE 00 00 and CDR_LE 00 01, \
         i.e. XCDR1, are ROS 2 message encodings)"
    )]
    UnsupportedRepresentation([u8; 2]),
    #[error("malformed CDR body: {0}")]
    Body(#[from] cdr_body::Error),
    #[error("{trailing} bytes follow the CDR body (at most {MAX_TRAILING_PADDING} bytes of padding are allowed): wrong message type?")]
    TrailingBytes { trailing: usize },
}

/// Serializes a message as a ROS 2 payload: `00 01 00 00` followed by the
/// little-endian CDR body. Fails only for values CDR cannot represent (a sequence
/// whose length is unknown before it is written, a failing custom `Serialize`),
/// which the message structs never are.
pub fn try_to_cdr<T: Serialize>(value: &T) -> Result<Vec<u8>, cdr_body::Error> {
    let mut payload = Vec::with_capacity(64);
    payload.extend_from_slice(&CDR_LE_HEADER);
    cdr_body::to_writer::<T, LittleEndian, _>(&mut payload, value)?;
    Ok(payload)
}

/// Serializes a message as a ROS 2 payload (see [`try_to_cdr`]).
///
/// # Panics
/// Only for a type CDR cannot represent, which no ROS message mirror is: derived
/// `Serialize` on structs, strings, numbers and `Vec`s always succeeds.
pub fn to_cdr<T: Serialize>(value: &T) -> Vec<u8> {
    try_to_cdr(value).expect("a ROS message mirror always has a CDR representation")
}

/// Deserializes a ROS 2 payload (encapsulation header + body) in either byte order.
///
/// The options bytes (header bytes 2-3) are ignored, as every ROS 2 RMW does for
/// plain CDR; up to 3 trailing padding bytes are accepted, more are an error.
pub fn from_cdr<T: DeserializeOwned>(payload: &[u8]) -> Result<T, CdrError> {
    let (header, body) = payload
        .split_first_chunk::<4>()
        .ok_or(CdrError::MissingHeader(payload.len()))?;
    let representation = [header[0], header[1]];
    let (value, consumed) = match representation {
        CDR_LE => cdr_body::from_bytes::<T, LittleEndian>(body)?,
        CDR_BE => cdr_body::from_bytes::<T, BigEndian>(body)?,
        other => return Err(CdrError::UnsupportedRepresentation(other)),
    };
    let trailing = body.len() - consumed;
    if trailing > MAX_TRAILING_PADDING {
        return Err(CdrError::TrailingBytes { trailing });
    }
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::*;

    fn sample_plan() -> ContactPlan {
        let foot = |name: &str, x: f64| Contact {
            name: name.into(),
            contact_type: Contact::SURFACE,
            pose: Pose {
                position: Point { x, y: 0.1, z: 0.0 },
                orientation: Quaternion::default(),
            },
            half_length_x: 0.11,
            half_length_y: 0.05,
            friction_coefficient: 0.8,
            max_normal_force: 0.0,
        };
        ContactPlan {
            header: Header {
                stamp: Time { sec: 3, nanosec: 7 },
                frame_id: "world".into(),
            },
            plan_id: "walk-1".into(),
            mass: 42.0,
            contacts: vec![foot("left_foot", 0.0), foot("right_foot", 0.3)],
            phases: vec![
                ContactPhase {
                    duration: 0.4,
                    active_contacts: vec!["left_foot".into(), "right_foot".into()],
                },
                ContactPhase {
                    duration: 0.2,
                    active_contacts: vec![],
                },
            ],
            final_condition: ContactPlan::FINAL_FIXED,
            final_com: Point {
                x: 0.3,
                y: 0.0,
                z: 0.9,
            },
            ..Default::default()
        }
    }

    /// Hand-computed bytes of a small message: pins the header, the alignment
    /// relative to the body start (not the header) and the string encoding.
    #[test]
    fn layout_of_a_contact_phase() {
        let phase = ContactPhase {
            duration: 0.5,
            active_contacts: vec!["ab".into()],
        };
        let mut expected = CDR_LE_HEADER.to_vec();
        expected.extend_from_slice(&0.5f64.to_le_bytes()); // body offset 0: float64
        expected.extend_from_slice(&1u32.to_le_bytes()); // sequence length
        expected.extend_from_slice(&3u32.to_le_bytes()); // string length incl. NUL
        expected.extend_from_slice(b"ab\0");
        assert_eq!(to_cdr(&phase), expected);
        assert_eq!(from_cdr::<ContactPhase>(&expected).unwrap(), phase);
    }

    /// A uint8 followed by a float64: 7 padding bytes, counted from the body start.
    #[test]
    fn alignment_is_relative_to_the_body() {
        let trajectory = CentroidalTrajectory {
            status: CentroidalTrajectory::INVALID_PLAN,
            message: String::new(),
            angular_momentum_cost: 1.0,
            ..Default::default()
        };
        let bytes = to_cdr(&trajectory);
        // header(4) | stamp 8 | frame_id len 4 + NUL 1 | pad 3 | plan_id 4 + 1 | pad 3
        // | iteration 4 (body 24..28) | status 1 (28) | pad 3 | message 4 + 1 (32..37)
        // | pad 3 | cost 8 (40..48)
        let body = &bytes[4..];
        assert_eq!(body[28], CentroidalTrajectory::INVALID_PLAN);
        assert_eq!(&body[40..48], &1.0f64.to_le_bytes());
    }

    #[test]
    fn round_trip_both_byte_orders() {
        let plan = sample_plan();
        let le = to_cdr(&plan);
        assert_eq!(&le[..4], &CDR_LE_HEADER);
        assert_eq!(from_cdr::<ContactPlan>(&le).unwrap(), plan);

        let mut be = vec![0x00, 0x00, 0x00, 0x00];
        be.extend(cdr_body::to_vec::<_, BigEndian>(&plan).unwrap());
        assert_ne!(be[4..], le[4..]);
        assert_eq!(from_cdr::<ContactPlan>(&be).unwrap(), plan);
    }

    #[test]
    fn accepts_padding_rejects_more() {
        let plan = sample_plan();
        let mut bytes = to_cdr(&plan);
        // Options bytes announcing padding, as Fast DDS and Cyclone write them.
        bytes[3] = 0x03;
        bytes.extend_from_slice(&[0, 0, 0]);
        assert_eq!(from_cdr::<ContactPlan>(&bytes).unwrap(), plan);
        bytes.push(0);
        assert!(matches!(
            from_cdr::<ContactPlan>(&bytes),
            Err(CdrError::TrailingBytes { trailing: 4 })
        ));
    }

    #[test]
    fn rejects_bad_headers() {
        assert!(matches!(
            from_cdr::<ContactPhase>(&[0x00, 0x01]),
            Err(CdrError::MissingHeader(2))
        ));
        let mut bytes = to_cdr(&sample_plan());
        for rep in [[0x00, 0x07], [0x00, 0x09], [0x00, 0x03], [0x01, 0x01]] {
            bytes[..2].copy_from_slice(&rep); // XCDR2, PL_CDR_LE, garbage
            assert!(matches!(
                from_cdr::<ContactPlan>(&bytes),
                Err(CdrError::UnsupportedRepresentation(r)) if r == rep
            ));
        }
    }

    /// Every strict prefix of a valid payload is an error, never a panic or a value.
    #[test]
    fn truncated_payloads_are_errors() {
        let trajectory = CentroidalTrajectory {
            plan_id: "p".into(),
            contact_names: vec!["left_foot".into(), "right_hand".into()],
            knots: vec![
                CentroidalKnot {
                    wrenches: vec![Wrench::default(); 2],
                    ..Default::default()
                };
                3
            ],
            ..Default::default()
        };
        let bytes = to_cdr(&trajectory);
        for len in 0..bytes.len() {
            assert!(
                from_cdr::<CentroidalTrajectory>(&bytes[..len]).is_err(),
                "prefix of {len} of {} bytes decoded",
                bytes.len()
            );
        }
    }

    /// Huge length prefixes must fail quickly without reserving memory for them.
    #[test]
    fn huge_length_prefixes_fail_without_allocating() {
        let mut bytes = to_cdr(&ContactPhase {
            duration: 1.0,
            active_contacts: vec![],
        });
        // body: f64 (0..8), sequence length (8..12)
        bytes[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        let started = std::time::Instant::now();
        assert!(matches!(
            from_cdr::<ContactPhase>(&bytes),
            Err(CdrError::Body(_))
        ));
        // A sequence of one string whose length prefix is 0xFFFFFFFF.
        bytes[12..16].copy_from_slice(&1u32.to_le_bytes());
        bytes.extend_from_slice(&u32::MAX.to_le_bytes());
        assert!(from_cdr::<ContactPhase>(&bytes).is_err());
        // Same for a sequence of structs (wrenches) and for big-endian payloads.
        let mut knot = to_cdr(&CentroidalKnot::default());
        let count_at = knot.len() - 4;
        knot[count_at..].copy_from_slice(&u32::MAX.to_le_bytes());
        knot.extend_from_slice(&[0u8; 48]); // one wrench, then end of input
        assert!(from_cdr::<CentroidalKnot>(&knot).is_err());
        knot[1] = 0x00;
        assert!(from_cdr::<CentroidalKnot>(&knot).is_err());
        assert!(started.elapsed() < std::time::Duration::from_secs(1));
    }

    #[test]
    fn invalid_utf8_is_an_error() {
        let mut bytes = to_cdr(&ContactPhase {
            duration: 1.0,
            active_contacts: vec!["ab".into()],
        });
        let at = bytes.len() - 3;
        bytes[at] = 0xff;
        assert!(matches!(
            from_cdr::<ContactPhase>(&bytes),
            Err(CdrError::Body(_))
        ));
    }

    /// A small deterministic fuzzer (xorshift, no extra dependency): random bytes,
    /// random corruptions and truncations of valid payloads. Decoding may succeed or
    /// fail, but must return.
    #[test]
    fn fuzzed_payloads_never_panic() {
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let valid = [
            to_cdr(&sample_plan()),
            to_cdr(&CentroidalTrajectory {
                contact_names: vec!["a".into(), "é".into()],
                knots: vec![
                    CentroidalKnot {
                        wrenches: vec![Wrench::default(); 2],
                        ..Default::default()
                    };
                    4
                ],
                ..Default::default()
            }),
        ];
        for round in 0..20_000 {
            let mut bytes = if round % 4 == 0 {
                let len = (next() % 256) as usize;
                let mut random: Vec<u8> = (0..len).map(|_| next() as u8).collect();
                if random.len() >= 2 {
                    random[..2].copy_from_slice(&CDR_LE);
                }
                random
            } else {
                valid[round % valid.len()].clone()
            };
            for _ in 0..(next() % 4) {
                if bytes.is_empty() {
                    break;
                }
                let at = (next() as usize) % bytes.len();
                bytes[at] = match next() % 3 {
                    0 => 0xff,
                    1 => 0x00,
                    _ => next() as u8,
                };
            }
            if next() % 2 == 0 {
                let keep = (next() as usize) % (bytes.len() + 1);
                bytes.truncate(keep);
            }
            let _ = from_cdr::<ContactPlan>(&bytes);
            let _ = from_cdr::<CentroidalTrajectory>(&bytes);
            let _ = from_cdr::<CentroidalState>(&bytes);
        }
    }
}

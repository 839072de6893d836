//! Framing: payload + CRC-32C, COBS-encoded, ended by a 0x00 delimiter.
//!
//! On the wire a frame is `COBS(payload ++ crc32c(payload) as u32 LE) 0x00`.
//! The CRC is CRC-32C (Castagnoli): polynomial 0x1EDC6F41, reflected in
//! and out, init 0xFFFFFFFF, final xor 0xFFFFFFFF (check value of
//! "123456789" is 0xE3069283). A receiver accumulates bytes up to each
//! 0x00, COBS-decodes, checks the CRC, then parses the payload.

use crc::{Crc, CRC_32_ISCSI};

use super::protocol::{Frame, PayloadError, HEADER_LEN};

/// The CRC used by the link (CRC-32C).
pub const CRC32C: Crc<u32> = Crc::<u32>::new(&CRC_32_ISCSI);
/// The frame delimiter.
pub const DELIMITER: u8 = 0x00;
/// Largest encoded frame accepted (bytes before the delimiter); longer runs
/// are discarded up to the next delimiter.
pub const MAX_ENCODED_LEN: usize = 128;

/// Why a received frame was rejected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// COBS decoding failed, or the frame is too long or too short.
    #[error("bad framing: {0}")]
    Framing(String),
    /// The CRC does not match.
    #[error("CRC mismatch: frame says 0x{got:08x}, computed 0x{computed:08x}")]
    Crc {
        /// The CRC in the frame.
        got: u32,
        /// The CRC computed over the payload.
        computed: u32,
    },
    /// The CRC passed but the payload is not a valid frame.
    #[error("bad payload: {0}")]
    Payload(#[from] PayloadError),
}

impl FrameError {
    /// Whether this is a CRC error (as opposed to a decode error).
    pub fn is_crc(&self) -> bool {
        matches!(self, FrameError::Crc { .. })
    }
}

/// Encode a frame for the wire, delimiter included.
pub fn encode_frame(frame: &Frame) -> Vec<u8> {
    let mut payload = frame.encode_payload();
    let crc = CRC32C.checksum(&payload);
    payload.extend_from_slice(&crc.to_le_bytes());
    let mut out = cobs::encode_vec(&payload);
    out.push(DELIMITER);
    out
}

/// Decode one encoded frame (the bytes between delimiters, delimiter excluded).
pub fn decode_frame(encoded: &[u8]) -> Result<Frame, FrameError> {
    if encoded.is_empty() {
        return Err(FrameError::Framing("empty frame".into()));
    }
    if encoded.len() > MAX_ENCODED_LEN {
        return Err(FrameError::Framing(format!(
            "frame of {} bytes exceeds {MAX_ENCODED_LEN}",
            encoded.len()
        )));
    }
    if encoded.contains(&DELIMITER) {
        return Err(FrameError::Framing("delimiter inside a frame".into()));
    }
    let raw = cobs::decode_vec(encoded).map_err(|e| FrameError::Framing(format!("COBS: {e:?}")))?;
    if raw.len() < HEADER_LEN + 4 {
        return Err(FrameError::Framing(format!(
            "frame of {} bytes is shorter than header + CRC ({})",
            raw.len(),
            HEADER_LEN + 4
        )));
    }
    let (payload, crc_bytes) = raw.split_at(raw.len() - 4);
    let got = u32::from_le_bytes([crc_bytes[0], crc_bytes[1], crc_bytes[2], crc_bytes[3]]);
    let computed = CRC32C.checksum(payload);
    if got != computed {
        return Err(FrameError::Crc { got, computed });
    }
    Ok(Frame::decode_payload(payload)?)
}

/// A streaming frame decoder: feed it bytes as they arrive, it yields the
/// frames (or the reason each bad one was rejected).
#[derive(Debug, Default)]
pub struct FrameDecoder {
    buf: Vec<u8>,
    overflow: bool,
}

impl FrameDecoder {
    /// A decoder with an empty buffer.
    pub fn new() -> Self {
        Self::default()
    }

    /// Feed bytes; every complete frame (or its error) is passed to `sink`
    /// in order. Empty runs between delimiters are ignored (a sender may
    /// start with a delimiter to flush the receiver).
    pub fn feed(&mut self, bytes: &[u8], mut sink: impl FnMut(Result<Frame, FrameError>)) {
        for &b in bytes {
            if b == DELIMITER {
                if self.overflow {
                    sink(Err(FrameError::Framing(format!(
                        "frame longer than {MAX_ENCODED_LEN} bytes"
                    ))));
                } else if !self.buf.is_empty() {
                    sink(decode_frame(&self.buf));
                }
                self.buf.clear();
                self.overflow = false;
            } else if self.buf.len() >= MAX_ENCODED_LEN {
                self.overflow = true;
            } else {
                self.buf.push(b);
            }
        }
    }

    /// Drop any partial frame (after a reconnect).
    pub fn reset(&mut self) {
        self.buf.clear();
        self.overflow = false;
    }
}

#[cfg(test)]
mod tests {
    use super::super::protocol::*;
    use super::super::scale::SensorScale;
    use super::*;
    use proptest::prelude::*;

    fn status() -> BoardStatus {
        BoardStatus {
            seq: 77,
            echo_seq: 76,
            timestamp_us: 123_456_789_012,
            encoder: -40_000,
            adc: [17, 4095],
            switches: switch_bit::HOME1 | switch_bit::limit_max(2),
            tools: ToolStates {
                spray_valve: true,
                dispenser_busy: true,
                ..ToolStates::default()
            },
            dispenser_done: 12_345,
            faults: fault_bit::WATCHDOG | fault_bit::stall(1),
            pwm_applied: [0, -32767, 32767],
            current_ma: [-1500, 0, 6000],
            watchdog_trip_us: 99,
        }
    }

    fn frames() -> Vec<Frame> {
        vec![
            Frame::Hello {
                seq: 0,
                hello: Hello {
                    version: PROTOCOL_VERSION,
                    cycle_hz: 250,
                    watchdog_frames: 10,
                },
            },
            Frame::HelloAck {
                seq: 1,
                info: BoardInfo {
                    version: PROTOCOL_VERSION,
                    accepted: true,
                    axes: 3,
                    cycle_hz: 250,
                    watchdog_frames: 10,
                    capabilities: capability_bit::SPRAY | capability_bit::SIMULATED,
                    dispenser_steps_per_turn: 200,
                    scale: SensorScale::default(),
                },
            },
            Frame::Command {
                seq: 0xDEAD_BEEF,
                cmd: HostCommand {
                    pwm: [raw_to_duty(16384), -1.0, 0.0],
                    tools: ToolOutputs {
                        spray_valve: true,
                        conveyor_run: true,
                        ..ToolOutputs::default()
                    },
                    dispenser_target: 400,
                    clear_faults: true,
                },
            },
            Frame::Status(status()),
        ]
    }

    #[test]
    fn every_frame_type_round_trips() {
        for f in frames() {
            let wire = encode_frame(&f);
            assert_eq!(*wire.last().unwrap(), DELIMITER);
            assert!(!wire[..wire.len() - 1].contains(&DELIMITER));
            let back = decode_frame(&wire[..wire.len() - 1]).unwrap();
            // The HELLO-ACK's encoder scale and home edge travel as f32.
            assert_eq!(back, f);
        }
    }

    #[test]
    fn crc_is_crc32c() {
        assert_eq!(CRC32C.checksum(b"123456789"), 0xE306_9283);
    }

    #[test]
    fn stream_decoder_splits_frames_across_reads() {
        let mut wire = vec![DELIMITER];
        for f in frames() {
            wire.extend(encode_frame(&f));
        }
        let mut dec = FrameDecoder::new();
        let mut got = Vec::new();
        for chunk in wire.chunks(3) {
            dec.feed(chunk, |r| got.push(r.unwrap()));
        }
        assert_eq!(got, frames());
    }

    #[test]
    fn single_bit_flip_is_caught_by_the_crc() {
        let f = Frame::Status(status());
        let payload = {
            let wire = encode_frame(&f);
            cobs::decode_vec(&wire[..wire.len() - 1]).unwrap()
        };
        for i in 0..payload.len() * 8 {
            let mut p = payload.clone();
            p[i / 8] ^= 1 << (i % 8);
            let mut enc = cobs::encode_vec(&p);
            enc.push(0);
            let err = decode_frame(&enc[..enc.len() - 1]).unwrap_err();
            assert!(err.is_crc(), "bit {i}: {err}");
        }
    }

    #[test]
    fn wrong_length_and_unknown_type_are_named() {
        let mut p = vec![0x7F, 0, 0, 0, 0];
        let crc = CRC32C.checksum(&p);
        p.extend_from_slice(&crc.to_le_bytes());
        let enc = cobs::encode_vec(&p);
        let e = decode_frame(&enc).unwrap_err().to_string();
        assert!(e.contains("unknown frame type 0x7f"), "{e}");
        let mut p = vec![frame_type::COMMAND, 1, 0, 0, 0, 9];
        let crc = CRC32C.checksum(&p);
        p.extend_from_slice(&crc.to_le_bytes());
        let e = decode_frame(&cobs::encode_vec(&p)).unwrap_err().to_string();
        assert!(e.contains("expected 12"), "{e}");
    }

    #[test]
    fn overlong_garbage_is_skipped_and_the_next_frame_decodes() {
        let mut wire = vec![0x55; 1000];
        wire.push(DELIMITER);
        let f = frames()[2];
        wire.extend(encode_frame(&f));
        let mut dec = FrameDecoder::new();
        let mut ok = Vec::new();
        let mut bad = 0;
        dec.feed(&wire, |r| match r {
            Ok(f) => ok.push(f),
            Err(_) => bad += 1,
        });
        assert_eq!(ok, vec![f]);
        assert_eq!(bad, 1);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(1000))]

        /// Random bytes never panic the decoder.
        #[test]
        fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
            let mut dec = FrameDecoder::new();
            dec.feed(&bytes, |_| {});
            let _ = decode_frame(&bytes);
        }

        /// Random corruption of a valid frame's wire bytes is never decoded
        /// as a different valid frame (with CRC-32C the odds of a miss are
        /// 2^-32 per corrupted frame: none in these cases).
        #[test]
        fn corrupted_frames_never_decode_as_another_frame(
            which in 0usize..4,
            flips in proptest::collection::vec((any::<usize>(), 1u8..=255), 1..6),
        ) {
            let f = frames()[which];
            let mut wire = encode_frame(&f);
            let n = wire.len();
            for (pos, mask) in flips {
                wire[pos % n] ^= mask;
            }
            let mut dec = FrameDecoder::new();
            dec.feed(&wire, |r| {
                if let Ok(g) = r {
                    assert_eq!(g, f, "corruption produced a different valid frame");
                }
            });
        }
    }
}

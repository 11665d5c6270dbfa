//! Topics as raw CDR: samples read and written without decoding, for the domain bridge (which
//! forwards any type it is told the name of) and for recording. A sample is the serialized
//! payload after the 4-byte encapsulation header, with its representation.
//!
//! Written here because RustDDS's adapters are typed; this one is a byte copy. The writer
//! emits little-endian CDR (what every DDS on x86 and ARM sends); a big-endian sample is
//! counted and not forwarded, since re-encoding it would need its type.

use bytes::Bytes;
use ros2_client::dds::rustdds::RepresentationIdentifier;
use ros2_client::dds::rustdds::no_key::{
    Decode, DefaultDecoder, DeserializerAdapter, SerializerAdapter,
};

/// One sample, still serialized.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawCdr {
    /// True when little-endian CDR.
    pub little_endian: bool,
    /// The payload (no encapsulation header).
    pub payload: Vec<u8>,
}

impl RawCdr {
    /// The sample as a ROS 2 bag stores it: encapsulation header, then payload.
    pub fn with_header(&self) -> Vec<u8> {
        let mut v = Vec::with_capacity(4 + self.payload.len());
        v.extend_from_slice(&[0, if self.little_endian { 1 } else { 0 }, 0, 0]);
        v.extend_from_slice(&self.payload);
        v
    }
}

/// The (de)serializer adapter of [`RawCdr`].
pub struct RawAdapter;

/// Never fails: every byte string is a raw sample.
#[derive(Debug, thiserror::Error)]
#[error("raw CDR")]
pub struct Never;

/// The decoder of [`RawAdapter`].
#[derive(Clone)]
pub struct RawDecoder;

impl Decode<'_, RawCdr> for RawDecoder {
    type Error = Never;
    fn decode_bytes(
        self,
        input_bytes: &[u8],
        encoding: RepresentationIdentifier,
    ) -> Result<RawCdr, Never> {
        Ok(RawCdr {
            little_endian: encoding == RepresentationIdentifier::CDR_LE,
            payload: input_bytes.to_vec(),
        })
    }
}

impl DeserializerAdapter<RawCdr> for RawAdapter {
    type Error = Never;
    type Decoded = RawCdr;
    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[
            RepresentationIdentifier::CDR_LE,
            RepresentationIdentifier::CDR_BE,
        ]
    }
    fn transform_decoded(decoded: RawCdr) -> RawCdr {
        decoded
    }
}

impl DefaultDecoder<RawCdr> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

impl SerializerAdapter<RawCdr> for RawAdapter {
    type Error = Never;
    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }
    fn to_bytes(value: &RawCdr) -> Result<Bytes, Never> {
        Ok(Bytes::from(value.payload.clone()))
    }
}

/// Serializes a typed message as little-endian CDR (payload only).
pub fn to_cdr<M: serde::Serialize>(m: &M) -> Result<Vec<u8>, String> {
    ros2_client::dds::rustdds::cdr_encoding::to_vec::<M, byteorder::LittleEndian>(m)
        .map_err(|e| e.to_string())
}

//! The wire form of the exchanged messages: the ROS 2 interface definitions in `msgs/msg/*.msg`
//! (package `dumpsim_msgs`) and their CDR encoding.
//!
//! CDR as ROS 2 puts it on the wire and in rosbag2/MCAP files: a 4-byte encapsulation header
//! `00 01 00 00` (CDR, little-endian) followed by the fields in declaration order, each primitive
//! aligned to its own size (at most 8) counted from the end of the header; a sequence is a `uint32`
//! element count followed by the elements; a string is a `uint32` length including the terminating
//! NUL, the bytes and the NUL (OMG CDR, DDS-XTypes 1.3 §7.4 "XCDR1").
//!
//! Every message struct is declared once, through [`wire_message!`], which derives from its field
//! list the `.msg` table ([`WireMessage::FIELDS`]), the encoder and the decoder; a test checks the
//! table against the `.msg` files name by name and type by type, since CDR is positional and a
//! mismatch is silent.

use crate::math::Real;

/// CDR encapsulation header: CDR_LE, options 0.
pub const ENCAPSULATION_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Errors decoding a message.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum WireError {
    /// Not CDR little-endian.
    #[error("unsupported CDR encapsulation {0:02x?} (expected 00 01 00 00, CDR little-endian)")]
    Encapsulation([u8; 4]),
    /// Ran out of bytes.
    #[error("message truncated: field `{field}` needs {needed} bytes at offset {offset}, only {len} in the buffer")]
    Truncated {
        /// Field being read.
        field: &'static str,
        /// Bytes needed.
        needed: usize,
        /// Offset in the payload.
        offset: usize,
        /// Payload length.
        len: usize,
    },
    /// A string that is not UTF-8 or not NUL-terminated.
    #[error("field `{0}` is not a NUL-terminated UTF-8 string")]
    BadString(&'static str),
    /// An enumerated value out of range.
    #[error("field `{field}` has the unknown value {value}")]
    BadValue {
        /// The message field, as named in the `.msg` file.
        field: &'static str,
        /// The code read, which the contract does not define.
        value: u64,
    },
    /// Bytes left over.
    #[error("{0} bytes left over after the last field")]
    Trailing(usize),
}

/// Writes CDR (little-endian) after the encapsulation header.
#[derive(Debug, Default)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl CdrWriter {
    /// A writer with the header already written.
    pub fn new() -> Self {
        Self {
            buf: ENCAPSULATION_LE.to_vec(),
        }
    }
    fn align(&mut self, n: usize) {
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }
    /// `uint8`.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// `uint32`.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// `int32`.
    pub fn i32(&mut self, v: i32) {
        self.u32(v as u32);
    }
    /// `uint64`.
    pub fn u64(&mut self, v: u64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// `float64`.
    pub fn f64(&mut self, v: Real) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// `string`.
    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
    /// `uint32[]`.
    pub fn seq_u32(&mut self, v: &[u32]) {
        self.u32(v.len() as u32);
        for &x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
    }
    /// `uint8[]`.
    pub fn seq_u8(&mut self, v: &[u8]) {
        self.u32(v.len() as u32);
        self.buf.extend_from_slice(v);
    }
    /// `float64[]`.
    pub fn seq_f64(&mut self, v: &[Real]) {
        self.u32(v.len() as u32);
        if !v.is_empty() {
            self.align(8);
        }
        for &x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
    }
    /// The bytes, header included.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// Reads CDR (little-endian) after the encapsulation header.
#[derive(Debug)]
pub struct CdrReader<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> CdrReader<'a> {
    /// Checks the header and positions after it.
    pub fn new(bytes: &'a [u8]) -> Result<Self, WireError> {
        if bytes.len() < 4 {
            return Err(WireError::Truncated {
                field: "encapsulation",
                needed: 4,
                offset: 0,
                len: bytes.len(),
            });
        }
        let h = [bytes[0], bytes[1], bytes[2], bytes[3]];
        if h != ENCAPSULATION_LE {
            return Err(WireError::Encapsulation(h));
        }
        Ok(Self {
            data: &bytes[4..],
            pos: 0,
        })
    }
    fn take(&mut self, field: &'static str, n: usize, align: usize) -> Result<&'a [u8], WireError> {
        let start = self.pos.div_ceil(align) * align;
        if start + n > self.data.len() {
            return Err(WireError::Truncated {
                field,
                needed: n,
                offset: start,
                len: self.data.len(),
            });
        }
        self.pos = start + n;
        Ok(&self.data[start..start + n])
    }
    /// `uint8`.
    pub fn u8(&mut self, f: &'static str) -> Result<u8, WireError> {
        Ok(self.take(f, 1, 1)?[0])
    }
    /// `uint32`.
    pub fn u32(&mut self, f: &'static str) -> Result<u32, WireError> {
        let b = self.take(f, 4, 4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    /// `int32`.
    pub fn i32(&mut self, f: &'static str) -> Result<i32, WireError> {
        Ok(self.u32(f)? as i32)
    }
    /// `uint64`.
    pub fn u64(&mut self, f: &'static str) -> Result<u64, WireError> {
        let b = self.take(f, 8, 8)?;
        Ok(u64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
    }
    /// `float64`.
    pub fn f64(&mut self, f: &'static str) -> Result<Real, WireError> {
        let b = self.take(f, 8, 8)?;
        Ok(Real::from_le_bytes(b.try_into().unwrap_or([0; 8])))
    }
    /// `string`.
    pub fn string(&mut self, f: &'static str) -> Result<String, WireError> {
        let n = self.u32(f)? as usize;
        let b = self.take(f, n, 1)?;
        match b.split_last() {
            Some((0, s)) => String::from_utf8(s.to_vec()).map_err(|_| WireError::BadString(f)),
            _ => Err(WireError::BadString(f)),
        }
    }
    /// `uint32[]`.
    pub fn seq_u32(&mut self, f: &'static str) -> Result<Vec<u32>, WireError> {
        let n = self.u32(f)? as usize;
        let b = self.take(f, n.checked_mul(4).unwrap_or(usize::MAX / 2), 4)?;
        Ok(b.chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }
    /// `uint8[]`.
    pub fn seq_u8(&mut self, f: &'static str) -> Result<Vec<u8>, WireError> {
        let n = self.u32(f)? as usize;
        Ok(self.take(f, n, 1)?.to_vec())
    }
    /// `float64[]`.
    pub fn seq_f64(&mut self, f: &'static str) -> Result<Vec<Real>, WireError> {
        let n = self.u32(f)? as usize;
        let align = if n == 0 { 1 } else { 8 };
        let b = self.take(f, n.checked_mul(8).unwrap_or(usize::MAX / 2), align)?;
        Ok(b.chunks_exact(8)
            .map(|c| Real::from_le_bytes(c.try_into().unwrap_or([0; 8])))
            .collect())
    }
    /// Refuses leftover bytes (beyond the padding to 4 that some writers add).
    pub fn end(&self) -> Result<(), WireError> {
        let left = self.data.len() - self.pos;
        if left >= 4 {
            return Err(WireError::Trailing(left));
        }
        Ok(())
    }
}

/// A value that CDR lays out in place: a primitive, a string, a sequence or a nested struct.
pub trait CdrField: Sized {
    /// Its type as a `.msg` file spells it.
    const ROS_TYPE: &'static str;
    /// Appends the value.
    fn write(&self, w: &mut CdrWriter);
    /// Reads the value of field `field` (named in errors).
    fn read(r: &mut CdrReader<'_>, field: &'static str) -> Result<Self, WireError>;
}

macro_rules! cdr_primitive {
    ($($t:ty, $ros:literal, $put:ident, $get:ident;)*) => {$(
        impl CdrField for $t {
            const ROS_TYPE: &'static str = $ros;
            fn write(&self, w: &mut CdrWriter) {
                w.$put(*self);
            }
            fn read(r: &mut CdrReader<'_>, field: &'static str) -> Result<Self, WireError> {
                r.$get(field)
            }
        }
    )*};
}

cdr_primitive! {
    u8, "uint8", u8, u8;
    u32, "uint32", u32, u32;
    i32, "int32", i32, i32;
    u64, "uint64", u64, u64;
    f64, "float64", f64, f64;
}

impl CdrField for String {
    const ROS_TYPE: &'static str = "string";
    fn write(&self, w: &mut CdrWriter) {
        w.string(self);
    }
    fn read(r: &mut CdrReader<'_>, field: &'static str) -> Result<Self, WireError> {
        r.string(field)
    }
}

impl CdrField for Vec<u32> {
    const ROS_TYPE: &'static str = "uint32[]";
    fn write(&self, w: &mut CdrWriter) {
        w.seq_u32(self);
    }
    fn read(r: &mut CdrReader<'_>, field: &'static str) -> Result<Self, WireError> {
        r.seq_u32(field)
    }
}

impl CdrField for Vec<u8> {
    const ROS_TYPE: &'static str = "uint8[]";
    fn write(&self, w: &mut CdrWriter) {
        w.seq_u8(self);
    }
    fn read(r: &mut CdrReader<'_>, field: &'static str) -> Result<Self, WireError> {
        r.seq_u8(field)
    }
}

impl CdrField for Vec<Real> {
    const ROS_TYPE: &'static str = "float64[]";
    fn write(&self, w: &mut CdrWriter) {
        w.seq_f64(self);
    }
    fn read(r: &mut CdrReader<'_>, field: &'static str) -> Result<Self, WireError> {
        r.seq_f64(field)
    }
}

/// A message with its ROS 2 type, its field list and its CDR form.
pub trait WireMessage: Sized {
    /// ROS 2 type name, `pkg/msg/Type`.
    const TYPE_NAME: &'static str;
    /// (ROS type, field name) in declaration order, as in the `.msg` file.
    const FIELDS: &'static [(&'static str, &'static str)];
    /// Appends the fields in declaration order.
    fn write_fields(&self, w: &mut CdrWriter);
    /// Reads the fields in declaration order.
    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self, WireError>;
    /// CDR bytes with the encapsulation header.
    fn to_cdr(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        self.write_fields(&mut w);
        w.finish()
    }
    /// Decodes CDR bytes with the encapsulation header; refuses bytes left over.
    fn from_cdr(bytes: &[u8]) -> Result<Self, WireError> {
        let mut r = CdrReader::new(bytes)?;
        let m = Self::read_fields(&mut r)?;
        r.end()?;
        Ok(m)
    }
}

/// Declares a message struct and derives its [`WireMessage`] from the one field list: the `.msg`
/// field table (`FIELDS`, each type from its Rust type's [`CdrField::ROS_TYPE`]), the encoder and
/// the bounds-checked decoder. Serde derives on the same struct give the route ros2-client uses.
macro_rules! wire_message {
    (
        $(#[$meta:meta])*
        pub struct $name:ident : $ros:literal {
            $( $(#[$fmeta:meta])* pub $field:ident : $ty:ty ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        pub struct $name {
            $( $(#[$fmeta])* pub $field: $ty ),*
        }

        impl $crate::cosim::wire::WireMessage for $name {
            const TYPE_NAME: &'static str = $ros;
            const FIELDS: &'static [(&'static str, &'static str)] = &[
                $( (<$ty as $crate::cosim::wire::CdrField>::ROS_TYPE, stringify!($field)) ),*
            ];
            fn write_fields(&self, w: &mut $crate::cosim::wire::CdrWriter) {
                $( $crate::cosim::wire::CdrField::write(&self.$field, w); )*
            }
            fn read_fields(
                r: &mut $crate::cosim::wire::CdrReader<'_>,
            ) -> Result<Self, $crate::cosim::wire::WireError> {
                Ok(Self {
                    $( $field: $crate::cosim::wire::CdrField::read(r, stringify!($field))? ),*
                })
            }
        }
    };
}
pub(crate) use wire_message;

/// Fields of a `.msg` file: (type, name) in order; comments, blank lines and constants skipped.
pub fn parse_msg(text: &str) -> Vec<(String, String)> {
    text.lines()
        .map(|l| l.split('#').next().unwrap_or("").trim())
        .filter(|l| !l.is_empty() && !l.contains('='))
        .filter_map(|l| {
            let mut it = l.split_whitespace();
            Some((it.next()?.to_string(), it.next()?.to_string()))
        })
        .collect()
}

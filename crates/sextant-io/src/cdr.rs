//! A small, bounds-checked reader and writer for the two wire formats of ROS messages:
//! OMG CDR as ROS 2 uses it (XCDR1, plain, little or big endian) and the ROS 1
//! serialization.
//!
//! - **CDR** (ROS 2): a 4-byte encapsulation header (`00 01 00 00` little endian, `00 00
//!   00 00` big endian), then the body; every primitive is aligned to its own size,
//!   counted from the first byte **after** the header. A string is a `u32` length that
//!   counts the terminating NUL, the bytes, then the NUL. A sequence is a `u32` count then
//!   the elements; a fixed array has no count.
//! - **ROS 1**: little endian, no alignment, no header; strings are a `u32` length (no
//!   NUL) and the bytes; a `std_msgs/Header` starts with a `u32 seq`.
//!
//! Invariant: no input makes the reader panic or allocate more than the input's size:
//! every length is checked against the bytes that remain before anything is allocated.

/// A decoding failure: what was being read and where.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum CdrError {
    /// The message ended early.
    #[error("message ends at byte {len} while reading {what} at byte {at}")]
    Truncated {
        /// What was being read.
        what: &'static str,
        /// Offset of the read.
        at: usize,
        /// Length of the message.
        len: usize,
    },
    /// The encapsulation header names a representation we do not decode.
    #[error("unsupported CDR encapsulation {0:02x} {1:02x} (only plain CDR, little or big endian)")]
    Encapsulation(u8, u8),
    /// A string is not UTF-8 or lacks its terminating NUL.
    #[error("bad string at byte {0}")]
    BadString(usize),
}

/// Which serialization a payload uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wire {
    /// ROS 2 CDR (encapsulation header, aligned).
    Cdr,
    /// ROS 1 (unaligned, little endian).
    Ros1,
}

/// A cursor over one serialized message.
#[derive(Debug)]
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    origin: usize,
    little: bool,
    wire: Wire,
}

impl<'a> Reader<'a> {
    /// A reader for `data` in the given wire format (checks the CDR header).
    pub fn new(data: &'a [u8], wire: Wire) -> Result<Self, CdrError> {
        match wire {
            Wire::Ros1 => Ok(Self {
                buf: data,
                pos: 0,
                origin: 0,
                little: true,
                wire,
            }),
            Wire::Cdr => {
                if data.len() < 4 {
                    return Err(CdrError::Truncated {
                        what: "encapsulation header",
                        at: 0,
                        len: data.len(),
                    });
                }
                let little = match (data[0], data[1]) {
                    (0, 1) => true,
                    (0, 0) => false,
                    (a, b) => return Err(CdrError::Encapsulation(a, b)),
                };
                Ok(Self {
                    buf: data,
                    pos: 4,
                    origin: 4,
                    little,
                    wire,
                })
            }
        }
    }

    /// The wire format.
    pub fn wire(&self) -> Wire {
        self.wire
    }

    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }

    fn align(&mut self, n: usize, what: &'static str) -> Result<(), CdrError> {
        if self.wire == Wire::Cdr {
            let pad = (n - (self.pos - self.origin) % n) % n;
            if self.remaining() < pad {
                return Err(self.truncated(what));
            }
            self.pos += pad;
        }
        Ok(())
    }

    fn truncated(&self, what: &'static str) -> CdrError {
        CdrError::Truncated {
            what,
            at: self.pos,
            len: self.buf.len(),
        }
    }

    fn take<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], CdrError> {
        self.align(N, what)?;
        let bytes: [u8; N] = self
            .buf
            .get(self.pos..self.pos + N)
            .and_then(|s| s.try_into().ok())
            .ok_or_else(|| self.truncated(what))?;
        self.pos += N;
        Ok(bytes)
    }

    /// A `uint8`.
    pub fn u8(&mut self, what: &'static str) -> Result<u8, CdrError> {
        Ok(self.take::<1>(what)?[0])
    }

    /// A `uint32`.
    pub fn u32(&mut self, what: &'static str) -> Result<u32, CdrError> {
        let b = self.take::<4>(what)?;
        Ok(if self.little {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    }

    /// An `int32`.
    pub fn i32(&mut self, what: &'static str) -> Result<i32, CdrError> {
        Ok(self.u32(what)? as i32)
    }

    /// A `float32`.
    pub fn f32(&mut self, what: &'static str) -> Result<f32, CdrError> {
        Ok(f32::from_bits(self.u32(what)?))
    }

    /// A `float64`.
    pub fn f64(&mut self, what: &'static str) -> Result<f64, CdrError> {
        let b = self.take::<8>(what)?;
        Ok(f64::from_bits(if self.little {
            u64::from_le_bytes(b)
        } else {
            u64::from_be_bytes(b)
        }))
    }

    /// `n` consecutive `float64` (a fixed array).
    pub fn f64_array<const N: usize>(&mut self, what: &'static str) -> Result<[f64; N], CdrError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64(what)?;
        }
        Ok(out)
    }

    /// A string.
    pub fn string(&mut self, what: &'static str) -> Result<String, CdrError> {
        let len = self.u32(what)? as usize;
        if len > self.remaining() {
            return Err(self.truncated(what));
        }
        let start = self.pos;
        let bytes = &self.buf[start..start + len];
        self.pos += len;
        let text = match self.wire {
            Wire::Ros1 => bytes,
            Wire::Cdr => match bytes.split_last() {
                // An empty CDR string still has its NUL; tolerate a zero length too.
                None => bytes,
                Some((0, body)) => body,
                Some(_) => return Err(CdrError::BadString(start)),
            },
        };
        String::from_utf8(text.to_vec()).map_err(|_| CdrError::BadString(start))
    }

    /// A sequence count, checked against the bytes left for elements of `elem_size`.
    pub fn seq_len(&mut self, elem_size: usize, what: &'static str) -> Result<usize, CdrError> {
        let n = self.u32(what)? as usize;
        if n.saturating_mul(elem_size.max(1)) > self.remaining() {
            return Err(self.truncated(what));
        }
        Ok(n)
    }

    /// A `float32[]` sequence.
    pub fn f32_seq(&mut self, what: &'static str) -> Result<Vec<f32>, CdrError> {
        let n = self.seq_len(4, what)?;
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            out.push(self.f32(what)?);
        }
        Ok(out)
    }

    /// A `builtin_interfaces/Time` (ROS 2: `int32 sec, uint32 nanosec`; ROS 1: `time`,
    /// two `uint32`), as nanoseconds.
    pub fn time(&mut self, what: &'static str) -> Result<i64, CdrError> {
        let sec = match self.wire {
            Wire::Cdr => self.i32(what)? as i64,
            Wire::Ros1 => self.u32(what)? as i64,
        };
        let nsec = self.u32(what)? as i64;
        Ok(sec * 1_000_000_000 + nsec)
    }
}

/// A little-endian CDR writer (ROS 2), header included.
#[derive(Debug, Clone)]
pub struct Writer {
    buf: Vec<u8>,
}

impl Default for Writer {
    fn default() -> Self {
        Self::new()
    }
}

impl Writer {
    /// An empty message: just the encapsulation header.
    pub fn new() -> Self {
        Self {
            buf: vec![0, 1, 0, 0],
        }
    }

    fn align(&mut self, n: usize) {
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    /// A `uint8` / `int8`.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    /// A `uint32`.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// An `int32`.
    pub fn i32(&mut self, v: i32) {
        self.u32(v as u32);
    }

    /// A `float32`.
    pub fn f32(&mut self, v: f32) {
        self.u32(v.to_bits());
    }

    /// A `float64`.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A string (length with NUL, bytes, NUL).
    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    /// A `builtin_interfaces/Time` from nanoseconds (floor division: nanosec in [0, 1e9)).
    pub fn time(&mut self, stamp_ns: i64) {
        self.i32(stamp_ns.div_euclid(1_000_000_000) as i32);
        self.u32(stamp_ns.rem_euclid(1_000_000_000) as u32);
    }

    /// The serialized message.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_with_alignment() {
        let mut w = Writer::new();
        w.u8(7);
        w.f64(1.5);
        w.string("laser");
        w.f32(2.5);
        w.time(-1);
        let data = w.finish();
        // 4 header + 1 + 7 pad + 8 + 4 + 6 ("laser\0") + 2 pad + 4 + 8 = 44.
        assert_eq!(data.len(), 44);
        let mut r = Reader::new(&data, Wire::Cdr).unwrap();
        assert_eq!(r.u8("a").unwrap(), 7);
        assert_eq!(r.f64("b").unwrap(), 1.5);
        assert_eq!(r.string("c").unwrap(), "laser");
        assert_eq!(r.f32("d").unwrap(), 2.5);
        assert_eq!(r.time("e").unwrap(), -1);
        assert_eq!(r.remaining(), 0);
    }

    #[test]
    fn lengths_are_checked_before_allocating() {
        let mut w = Writer::new();
        w.u32(u32::MAX);
        let data = w.finish();
        let mut r = Reader::new(&data, Wire::Cdr).unwrap();
        assert!(matches!(
            r.f32_seq("ranges"),
            Err(CdrError::Truncated { .. })
        ));
        let mut r = Reader::new(&data, Wire::Cdr).unwrap();
        assert!(r.string("frame").is_err());
        assert!(Reader::new(&[0, 1], Wire::Cdr).is_err());
        assert_eq!(
            Reader::new(&[0, 7, 0, 0], Wire::Cdr).unwrap_err(),
            CdrError::Encapsulation(0, 7)
        );
    }

    #[test]
    fn big_endian_and_ros1() {
        let data = [0u8, 0, 0, 0, 0, 0, 0, 5];
        assert_eq!(Reader::new(&data, Wire::Cdr).unwrap().u32("x").unwrap(), 5);
        // ROS 1: no header, no alignment, strings without NUL.
        let data = [1u8, 2, 0, 0, 0, b'o', b'k'];
        let mut r = Reader::new(&data, Wire::Ros1).unwrap();
        assert_eq!(r.u8("x").unwrap(), 1);
        assert_eq!(r.string("s").unwrap(), "ok");
    }
}

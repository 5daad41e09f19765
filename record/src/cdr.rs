//! OMG CDR (XCDR1, "plain CDR") as ROS 2 serialises messages: a 4-byte encapsulation header, then the
//! fields in order, each primitive aligned to its own size counted from the end of the header.
//!
//! * Encapsulation header: `00 01 00 00` (CDR_LE) when writing; `00 00` (CDR_BE) and `00 01` are read.
//!   The two option bytes are written as zero and ignored when reading.
//! * Alignment: 4 for `int32`/`uint32` and string and sequence lengths, 8 for `float64`; padding bytes are
//!   zero. An empty sequence writes only its length (no padding for elements that are not there).
//! * `string`: `uint32` length including the terminating NUL, the UTF-8 bytes, the NUL.
//! * `T[]` (unbounded sequence): `uint32` element count, then the elements.
//!
//! No trailing padding is added after the last field (as `rosbags` and Fast-CDR write it).

/// The encapsulation header of little-endian plain CDR.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// A malformed CDR message: what was being read, where.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    #[error("CDR: message of {0} bytes is shorter than the 4-byte encapsulation header")]
    NoHeader(usize),
    #[error("CDR: unsupported encapsulation {0:02x} {1:02x} (expected 00 01 = CDR_LE or 00 00 = CDR_BE)")]
    Encapsulation(u8, u8),
    #[error("CDR: {what} at byte {at} runs past the end of the {len}-byte message")]
    Truncated {
        what: &'static str,
        at: usize,
        len: usize,
    },
    #[error("CDR: {what}: {message}")]
    Invalid { what: &'static str, message: String },
    #[error("CDR: {0} trailing bytes after the message")]
    Trailing(usize),
}

/// Writes one CDR_LE message into a reusable buffer.
#[derive(Debug, Default, Clone)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl CdrWriter {
    pub fn new() -> Self {
        let mut w = CdrWriter {
            buf: Vec::with_capacity(512),
        };
        w.reset();
        w
    }

    /// Starts a new message (keeps the allocation).
    pub fn reset(&mut self) {
        self.buf.clear();
        self.buf.extend_from_slice(&CDR_LE_HEADER);
    }

    fn align(&mut self, n: usize) {
        let pos = self.buf.len() - CDR_LE_HEADER.len();
        let pad = (n - pos % n) % n;
        self.buf.resize(self.buf.len() + pad, 0);
    }

    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    pub fn strings<S: AsRef<str>>(&mut self, v: &[S]) {
        self.u32(v.len() as u32);
        for s in v {
            self.string(s.as_ref());
        }
    }

    pub fn f64_seq(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        for &x in v {
            self.f64(x);
        }
    }

    /// The message written so far (header included).
    pub fn bytes(&self) -> &[u8] {
        &self.buf
    }

    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }
}

/// Reads one CDR message, checking every length against the bytes that are there.
#[derive(Debug, Clone)]
pub struct CdrReader<'a> {
    data: &'a [u8],
    /// Position in `data` (the header included).
    pos: usize,
    little: bool,
}

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header.
    pub fn new(data: &'a [u8]) -> Result<Self, CdrError> {
        if data.len() < 4 {
            return Err(CdrError::NoHeader(data.len()));
        }
        let little = match (data[0], data[1]) {
            (0x00, 0x01) => true,
            (0x00, 0x00) => false,
            (a, b) => return Err(CdrError::Encapsulation(a, b)),
        };
        Ok(CdrReader {
            data,
            pos: 4,
            little,
        })
    }

    fn align(&mut self, n: usize) {
        let rel = self.pos - 4;
        self.pos += (n - rel % n) % n;
    }

    fn take<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], CdrError> {
        self.align(N);
        let end = self.pos + N;
        if end > self.data.len() {
            return Err(CdrError::Truncated {
                what,
                at: self.pos,
                len: self.data.len(),
            });
        }
        let mut b = [0u8; N];
        b.copy_from_slice(&self.data[self.pos..end]);
        self.pos = end;
        Ok(b)
    }

    /// The next `N` bytes in the message's byte order, aligned to `N`.
    fn word<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], CdrError> {
        let mut b = self.take::<N>(what)?;
        if !self.little {
            b.reverse();
        }
        Ok(b)
    }

    pub fn u32(&mut self, what: &'static str) -> Result<u32, CdrError> {
        Ok(u32::from_le_bytes(self.word(what)?))
    }

    pub fn i32(&mut self, what: &'static str) -> Result<i32, CdrError> {
        Ok(i32::from_le_bytes(self.word(what)?))
    }

    pub fn f64(&mut self, what: &'static str) -> Result<f64, CdrError> {
        Ok(f64::from_le_bytes(self.word(what)?))
    }

    /// A sequence length, checked against the bytes left (each element needs at least `min_size`).
    fn count(&mut self, what: &'static str, min_size: usize) -> Result<usize, CdrError> {
        let n = self.u32(what)? as usize;
        let left = self.data.len().saturating_sub(self.pos);
        if n.saturating_mul(min_size) > left {
            return Err(CdrError::Truncated {
                what,
                at: self.pos,
                len: self.data.len(),
            });
        }
        Ok(n)
    }

    /// A string, borrowed from the message (no allocation).
    pub fn str(&mut self, what: &'static str) -> Result<&'a str, CdrError> {
        let n = self.count(what, 1)?;
        if n == 0 {
            return Err(CdrError::Invalid {
                what,
                message: "string length 0 (a CDR string includes its NUL)".into(),
            });
        }
        let data: &'a [u8] = self.data;
        let bytes = &data[self.pos..self.pos + n];
        self.pos += n;
        if bytes[n - 1] != 0 {
            return Err(CdrError::Invalid {
                what,
                message: "string is not NUL-terminated".into(),
            });
        }
        std::str::from_utf8(&bytes[..n - 1]).map_err(|e| CdrError::Invalid {
            what,
            message: format!("string is not UTF-8: {e}"),
        })
    }

    pub fn string(&mut self, what: &'static str) -> Result<String, CdrError> {
        self.str(what).map(str::to_owned)
    }

    /// A sequence length, checked against the bytes left (each element needs at least `min_size` bytes).
    pub fn seq_len(&mut self, what: &'static str, min_size: usize) -> Result<usize, CdrError> {
        self.count(what, min_size)
    }

    pub fn strings(&mut self, what: &'static str) -> Result<Vec<String>, CdrError> {
        let n = self.count(what, 5)?;
        (0..n).map(|_| self.string(what)).collect()
    }

    pub fn f64_seq(&mut self, what: &'static str) -> Result<Vec<f64>, CdrError> {
        let n = self.count(what, 8)?;
        (0..n).map(|_| self.f64(what)).collect()
    }

    /// Fails when more than 7 bytes follow the last field (up to 7 bytes of trailing alignment padding, which
    /// some writers add, are accepted).
    pub fn finish(self) -> Result<(), CdrError> {
        let left = self.data.len().saturating_sub(self.pos);
        if left > 7 {
            return Err(CdrError::Trailing(left));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_counts_from_the_end_of_the_header() {
        let mut w = CdrWriter::new();
        w.u32(1);
        w.f64(2.0);
        // header 4, u32 at body 0..4, pad 4, f64 at body 8..16
        assert_eq!(w.bytes().len(), 4 + 16);
        assert_eq!(&w.bytes()[4..8], &[1, 0, 0, 0]);
        assert_eq!(&w.bytes()[8..12], &[0, 0, 0, 0]);
        let mut r = CdrReader::new(w.bytes()).unwrap();
        assert_eq!(r.u32("a").unwrap(), 1);
        assert_eq!(r.f64("b").unwrap(), 2.0);
        r.finish().unwrap();
    }

    #[test]
    fn strings_and_empty_sequences() {
        let mut w = CdrWriter::new();
        w.string("a");
        w.f64_seq(&[]);
        w.f64_seq(&[1.5]);
        let b = w.bytes().to_vec();
        // "a": len 2, 'a', NUL, pad 2; empty seq: count only; count 1 (ends at 16), the double at 16.
        assert_eq!(b.len(), 4 + 4 + 2 + 2 + 4 + 4 + 8);
        let mut r = CdrReader::new(&b).unwrap();
        assert_eq!(r.string("s").unwrap(), "a");
        assert!(r.f64_seq("e").unwrap().is_empty());
        assert_eq!(r.f64_seq("f").unwrap(), vec![1.5]);
        r.finish().unwrap();
    }

    #[test]
    fn malformed_input_is_an_error_not_a_panic() {
        assert!(CdrReader::new(&[0, 1]).is_err());
        assert!(CdrReader::new(&[7, 7, 0, 0]).is_err());
        // A sequence count far beyond the data.
        let mut w = CdrWriter::new();
        w.u32(u32::MAX);
        let mut r = CdrReader::new(w.bytes()).unwrap();
        assert!(r.f64_seq("x").is_err());
        // A string without its NUL.
        let b = [0, 1, 0, 0, 2, 0, 0, 0, b'a', b'b'];
        assert!(CdrReader::new(&b).unwrap().string("s").is_err());
        // Truncated double.
        let b = [0, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 1, 2, 3];
        assert!(CdrReader::new(&b).unwrap().f64_seq("d").is_err());
    }
}

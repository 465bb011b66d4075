//! Serialized FMU state: self-describing, versioned and checksummed, so that a truncated,
//! bit-flipped, foreign or random blob is refused before anything is applied.
//!
//! Layout (little endian): magic "FMI2STAT", format version u32, token length u32, token
//! bytes, payload length u64, payload, FNV-1a-64 of all preceding bytes.

const MAGIC: &[u8; 8] = b"FMI2STAT";
/// Bump when the payload layout changes; older blobs are then refused with a clear message.
pub const FORMAT_VERSION: u32 = 5;

/// FNV-1a, 64 bit.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf29ce484222325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x100000001b3)
    })
}

#[derive(Default)]
pub struct Writer {
    buf: Vec<u8>,
}

impl Writer {
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    pub fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64s(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        v.iter().for_each(|&x| self.f64(x));
    }
    pub fn opt_f64(&mut self, v: Option<f64>) {
        self.u8(v.is_some() as u8);
        self.f64(v.unwrap_or(0.0));
    }
    /// Wraps the payload written so far into a complete blob for `token`.
    pub fn finish(self, token: &str) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.buf.len() + token.len() + 32);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(token.len() as u32).to_le_bytes());
        out.extend_from_slice(token.as_bytes());
        out.extend_from_slice(&(self.buf.len() as u64).to_le_bytes());
        out.extend_from_slice(&self.buf);
        let sum = fnv1a(&out);
        out.extend_from_slice(&sum.to_le_bytes());
        out
    }
}

pub struct Reader<'a> {
    rest: &'a [u8],
}

impl<'a> Reader<'a> {
    /// Checks the envelope of `blob` (magic, version, model token, lengths, checksum) and
    /// returns a reader over its payload.
    pub fn open(blob: &'a [u8], token: &str) -> Result<Self, String> {
        let head = 8 + 4 + 4;
        if blob.len() < head + 8 + 8 {
            return Err(format!(
                "state blob of {} bytes is too short to be one",
                blob.len()
            ));
        }
        if &blob[..8] != MAGIC {
            return Err("state blob does not start with the FMI2STAT magic".into());
        }
        let version = u32::from_le_bytes(blob[8..12].try_into().expect("4 bytes"));
        if version != FORMAT_VERSION {
            return Err(format!(
                "state blob has format version {version}; this FMU reads version {FORMAT_VERSION}"
            ));
        }
        let token_len = u32::from_le_bytes(blob[12..16].try_into().expect("4 bytes")) as usize;
        if token_len != token.len() || blob.len() < head + token_len + 16 {
            return Err("state blob belongs to another model (token length differs)".into());
        }
        if &blob[head..head + token_len] != token.as_bytes() {
            return Err(format!("state blob belongs to another model, not {token}"));
        }
        let at = head + token_len;
        let payload_len = u64::from_le_bytes(blob[at..at + 8].try_into().expect("8 bytes"));
        let expected = (at as u64 + 8)
            .saturating_add(payload_len)
            .saturating_add(8);
        if expected != blob.len() as u64 {
            return Err(format!(
                "state blob is {} bytes but its header announces {expected}",
                blob.len()
            ));
        }
        let end = blob.len() - 8;
        let sum = u64::from_le_bytes(blob[end..].try_into().expect("8 bytes"));
        if sum != fnv1a(&blob[..end]) {
            return Err("state blob checksum mismatch: the blob is corrupt".into());
        }
        Ok(Reader {
            rest: &blob[at + 8..end],
        })
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        if self.rest.len() < n {
            return Err("state blob payload ends early".into());
        }
        let (a, b) = self.rest.split_at(n);
        self.rest = b;
        Ok(a)
    }
    pub fn u8(&mut self) -> Result<u8, String> {
        Ok(self.take(1)?[0])
    }
    pub fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }
    pub fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    /// A finite f64, or an error naming `what`.
    pub fn finite(&mut self, what: &str) -> Result<f64, String> {
        let v = self.f64()?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(format!("state blob holds a non-finite {what}"))
        }
    }
    pub fn f64s(&mut self, expected_len: usize) -> Result<Vec<f64>, String> {
        let n = self.u32()? as usize;
        if n != expected_len {
            return Err(format!(
                "state blob holds {n} values where {expected_len} are expected"
            ));
        }
        (0..n).map(|_| self.f64()).collect()
    }
    pub fn opt_f64(&mut self) -> Result<Option<f64>, String> {
        let flag = self.u8()?;
        let v = self.f64()?;
        match flag {
            0 => Ok(None),
            1 => Ok(Some(v)),
            _ => Err("state blob holds an invalid option flag".into()),
        }
    }
    /// Fails unless every payload byte was read.
    pub fn end(&self) -> Result<(), String> {
        if self.rest.is_empty() {
            Ok(())
        } else {
            Err(format!(
                "state blob has {} unexpected trailing bytes",
                self.rest.len()
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_blob_of_another_model_or_version_is_refused_before_its_payload_is_read() {
        let mut w = Writer::default();
        w.f64(1.5);
        w.u8(2);
        let blob = w.finish("{model-a}");
        let mut r = Reader::open(&blob, "{model-a}").expect("own blob");
        assert_eq!((r.f64().unwrap(), r.u8().unwrap()), (1.5, 2));
        assert!(r.end().is_ok());
        let e = Reader::open(&blob, "{model-b}").err().unwrap();
        assert!(e.contains("another model"), "{e}");
        let mut old = blob.clone();
        old[8..12].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
        assert!(Reader::open(&old, "{model-a}")
            .err()
            .unwrap()
            .contains("format version"));
        // Reading past the payload is an error, not a panic.
        let mut r = Reader::open(&blob, "{model-a}").unwrap();
        r.f64().unwrap();
        r.u8().unwrap();
        assert!(r.u32().is_err());
    }
}

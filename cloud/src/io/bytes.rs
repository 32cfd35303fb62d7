//! Shared low-level reading for the file parsers: header lines and binary scalars.

use super::ParseError;

/// A scalar type as stored in a file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
}

impl Scalar {
    pub fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::I64 | Scalar::U64 | Scalar::F64 => 8,
        }
    }

    /// Decodes one value from exactly `self.size()` bytes.
    pub fn decode(self, b: &[u8], little_endian: bool) -> f64 {
        macro_rules! num {
            ($t:ty, $n:expr) => {{
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                if little_endian {
                    <$t>::from_le_bytes(a) as f64
                } else {
                    <$t>::from_be_bytes(a) as f64
                }
            }};
        }
        match self {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => num!(i16, 2),
            Scalar::U16 => num!(u16, 2),
            Scalar::I32 => num!(i32, 4),
            Scalar::U32 => num!(u32, 4),
            Scalar::I64 => num!(i64, 8),
            Scalar::U64 => num!(u64, 8),
            Scalar::F32 => num!(f32, 4),
            Scalar::F64 => num!(f64, 8),
        }
    }

    /// Whether a decoded value is an exact, non-negative integer usable as a count or index.
    pub fn as_index(value: f64) -> Option<usize> {
        (value >= 0.0 && value.fract() == 0.0 && value < u32::MAX as f64).then_some(value as usize)
    }
}

/// A forward-only reader over a byte buffer that knows its offset, for error messages.
pub struct Reader<'a> {
    data: &'a [u8],
    pub pos: usize,
    /// 1-based number of the next header line.
    pub line: usize,
}

impl<'a> Reader<'a> {
    pub fn new(data: &'a [u8]) -> Self {
        Self {
            data,
            pos: 0,
            line: 1,
        }
    }

    pub fn remaining(&self) -> &'a [u8] {
        &self.data[self.pos..]
    }

    /// The next line without its line ending, or `None` at the end of the data.
    pub fn next_line(&mut self) -> Result<Option<&'a str>, ParseError> {
        if self.pos >= self.data.len() {
            return Ok(None);
        }
        let rest = &self.data[self.pos..];
        let end = rest.iter().position(|&b| b == b'\n').unwrap_or(rest.len());
        let raw = &rest[..end];
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        let text = std::str::from_utf8(raw)
            .map_err(|_| ParseError::line(self.line, "header line is not valid text"))?;
        self.pos += (end + 1).min(rest.len());
        self.line += 1;
        Ok(Some(text))
    }

    /// Takes `n` bytes, or says how many were missing and where.
    pub fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], ParseError> {
        let available = self.data.len() - self.pos;
        if available < n {
            return Err(ParseError::byte(
                self.pos,
                format!("file ends inside {what}: needs {n} more bytes, has {available}"),
            ));
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    pub fn scalar(
        &mut self,
        s: Scalar,
        little_endian: bool,
        what: &str,
    ) -> Result<f64, ParseError> {
        let b = self.take(s.size(), what)?;
        Ok(s.decode(b, little_endian))
    }
}

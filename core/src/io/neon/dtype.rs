//! Record layouts of a native recording's `.raw` files, from their numpy-style `.dtype` texts.

use crate::{Error, Result};

/// A scalar type of a `.dtype` field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scalar {
    /// `uint8`.
    U8,
    /// `int8`.
    I8,
    /// `uint16`.
    U16,
    /// `int16`.
    I16,
    /// `uint32`.
    U32,
    /// `int32`.
    I32,
    /// `uint64`.
    U64,
    /// `int64`.
    I64,
    /// `float32`.
    F32,
    /// `float64`.
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Self> {
        Some(match s.trim_start_matches(['<', '=']) {
            "uint8" | "u1" => Scalar::U8,
            "int8" | "i1" => Scalar::I8,
            "uint16" | "u2" => Scalar::U16,
            "int16" | "i2" => Scalar::I16,
            "uint32" | "u4" => Scalar::U32,
            "int32" | "i4" => Scalar::I32,
            "uint64" | "u8" => Scalar::U64,
            "int64" | "i8" => Scalar::I64,
            "float32" | "f4" => Scalar::F32,
            "float64" | "f8" => Scalar::F64,
            _ => return None,
        })
    }
    /// Size in bytes.
    pub fn size(self) -> usize {
        match self {
            Scalar::U8 | Scalar::I8 => 1,
            Scalar::U16 | Scalar::I16 => 2,
            Scalar::U32 | Scalar::I32 | Scalar::F32 => 4,
            Scalar::U64 | Scalar::I64 | Scalar::F64 => 8,
        }
    }
}

/// A record layout: named little-endian scalars, packed (numpy's default for these files).
#[derive(Debug, Clone, PartialEq)]
pub struct Dtype {
    /// `(name, type, byte offset)`.
    pub fields: Vec<(String, Scalar, usize)>,
    /// Record size in bytes.
    pub size: usize,
}

impl Dtype {
    /// Parse `.dtype` text: a list of `("name", "type")` pairs. `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self> {
        let bad = |message: String| Error::Table { file: file.into(), line: 0, column: "dtype".into(), message };
        let mut fields = Vec::new();
        let mut offset = 0;
        let mut rest = text;
        while let Some(open) = rest.find('(') {
            let close = rest[open..].find(')').ok_or_else(|| bad("unclosed '('".into()))? + open;
            let inner = &rest[open + 1..close];
            let parts: Vec<&str> = inner.split(',').map(|p| p.trim().trim_matches(['"', '\''])).collect();
            let (name, ty) = match parts.as_slice() {
                [name, ty] | [name, ty, ""] => (*name, *ty),
                _ => return Err(bad(format!("field {inner:?} is not (\"name\", \"type\")"))),
            };
            let scalar = Scalar::parse(ty).ok_or_else(|| bad(format!("field {name:?}: unknown type {ty:?}")))?;
            fields.push((name.to_string(), scalar, offset));
            offset += scalar.size();
            rest = &rest[close + 1..];
        }
        if fields.is_empty() {
            return Err(bad("no fields".into()));
        }
        Ok(Self { fields, size: offset })
    }

    fn field(&self, name: &str, file: &str) -> Result<(Scalar, usize)> {
        self.fields.iter().find(|f| f.0 == name).map(|f| (f.1, f.2)).ok_or_else(|| Error::Table {
            file: file.into(),
            line: 0,
            column: name.into(),
            message: format!("missing from the dtype ({:?})", self.fields.iter().map(|f| &f.0).collect::<Vec<_>>()),
        })
    }

    /// Number of records in `bytes`; an error when the length is not a whole number of records.
    pub fn count(&self, bytes: &[u8], file: &str) -> Result<usize> {
        if self.size == 0 || !bytes.len().is_multiple_of(self.size) {
            return Err(Error::Table {
                file: file.into(),
                line: 0,
                column: "-".into(),
                message: format!(
                    "{} bytes is not a whole number of {}-byte records (truncated?)",
                    bytes.len(),
                    self.size
                ),
            });
        }
        Ok(bytes.len() / self.size)
    }

    /// Field `name` of every record, as `f64` (integers converted).
    pub fn column_f64(&self, bytes: &[u8], name: &str, file: &str) -> Result<Vec<f64>> {
        let (ty, off) = self.field(name, file)?;
        let n = self.count(bytes, file)?;
        Ok((0..n).map(|i| read_scalar(bytes, i * self.size + off, ty).0).collect())
    }

    /// Field `name` of every record, as `i64` (floats truncated; `u64` above `i64::MAX` saturate).
    pub fn column_i64(&self, bytes: &[u8], name: &str, file: &str) -> Result<Vec<i64>> {
        let (ty, off) = self.field(name, file)?;
        let n = self.count(bytes, file)?;
        Ok((0..n).map(|i| read_scalar(bytes, i * self.size + off, ty).1).collect())
    }
}

/// `(as f64, as i64)` of the scalar at `at` (zero past the end; callers check lengths first).
pub(super) fn read_scalar(b: &[u8], at: usize, ty: Scalar) -> (f64, i64) {
    let mut a = [0u8; 8];
    let n = ty.size();
    if let Some(src) = b.get(at..at + n) {
        a[..n].copy_from_slice(src);
    }
    match ty {
        Scalar::U8 => (f64::from(a[0]), i64::from(a[0])),
        Scalar::I8 => (f64::from(a[0] as i8), i64::from(a[0] as i8)),
        Scalar::U16 => {
            let v = u16::from_le_bytes([a[0], a[1]]);
            (f64::from(v), i64::from(v))
        }
        Scalar::I16 => {
            let v = i16::from_le_bytes([a[0], a[1]]);
            (f64::from(v), i64::from(v))
        }
        Scalar::U32 => {
            let v = u32::from_le_bytes([a[0], a[1], a[2], a[3]]);
            (f64::from(v), i64::from(v))
        }
        Scalar::I32 => {
            let v = i32::from_le_bytes([a[0], a[1], a[2], a[3]]);
            (f64::from(v), i64::from(v))
        }
        Scalar::F32 => {
            let v = f32::from_le_bytes([a[0], a[1], a[2], a[3]]);
            (f64::from(v), v as i64)
        }
        Scalar::U64 => {
            let v = u64::from_le_bytes(a);
            (v as f64, i64::try_from(v).unwrap_or(i64::MAX))
        }
        Scalar::I64 => {
            let v = i64::from_le_bytes(a);
            (v as f64, v)
        }
        Scalar::F64 => {
            let v = f64::from_le_bytes(a);
            (v, v as i64)
        }
    }
}

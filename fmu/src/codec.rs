//! The byte format of serialised FMU states: little-endian, f64 as exact bits, lengths as
//! u64. The reader checks every length against the bytes left and every flag byte, and
//! refuses non-finite reals where the caller asks for finite ones; no other module is
//! imported here.

/// A serialised state that could not be read.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct FormatError(pub String);

/// Writes the format.
#[derive(Debug, Default)]
pub struct Writer(pub Vec<u8>);

impl Writer {
    pub fn bytes(&mut self, b: &[u8]) {
        self.0.extend_from_slice(b);
    }
    pub fn u8(&mut self, x: u8) {
        self.0.push(x);
    }
    pub fn u64(&mut self, x: u64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    pub fn f64(&mut self, x: f64) {
        self.u64(x.to_bits());
    }
    pub fn bool(&mut self, x: bool) {
        self.0.push(x as u8);
    }
    pub fn len(&mut self, n: usize) {
        self.u64(n as u64);
    }
    pub fn f64s(&mut self, v: &[f64]) {
        self.len(v.len());
        for &x in v {
            self.f64(x);
        }
    }
    pub fn bools(&mut self, v: &[bool]) {
        self.len(v.len());
        for &x in v {
            self.bool(x);
        }
    }
    pub fn arrays<const N: usize>(&mut self, v: &[[f64; N]]) {
        self.len(v.len());
        for a in v {
            for &x in a {
                self.f64(x);
            }
        }
    }
    /// A length-prefixed byte string.
    pub fn blob(&mut self, b: &[u8]) {
        self.len(b.len());
        self.bytes(b);
    }
}

/// Reads the format.
#[derive(Debug)]
pub struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    pub fn new(b: &'a [u8]) -> Reader<'a> {
        Reader { b, at: 0 }
    }
    fn err(&self, what: &str) -> FormatError {
        FormatError(format!("{what} at byte {}", self.at))
    }
    pub fn take(&mut self, n: usize) -> Result<&'a [u8], FormatError> {
        match self.at.checked_add(n).filter(|&e| e <= self.b.len()) {
            Some(e) => {
                let s = &self.b[self.at..e];
                self.at = e;
                Ok(s)
            }
            None => Err(self.err("serialised state truncated")),
        }
    }
    pub fn u8(&mut self) -> Result<u8, FormatError> {
        Ok(self.take(1)?[0])
    }
    pub fn u64(&mut self) -> Result<u64, FormatError> {
        let mut a = [0u8; 8];
        a.copy_from_slice(self.take(8)?);
        Ok(u64::from_le_bytes(a))
    }
    pub fn f64(&mut self) -> Result<f64, FormatError> {
        Ok(f64::from_bits(self.u64()?))
    }
    /// A real that must be finite.
    pub fn finite(&mut self, what: &str) -> Result<f64, FormatError> {
        let x = self.f64()?;
        if x.is_finite() {
            Ok(x)
        } else {
            Err(FormatError(format!("{what} = {x}: must be finite")))
        }
    }
    pub fn bool(&mut self) -> Result<bool, FormatError> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            o => Err(self.err(&format!("bad boolean {o}"))),
        }
    }
    /// A length, at most the bytes left divided by the size of one element.
    pub fn len(&mut self, elem: usize) -> Result<usize, FormatError> {
        let n = self.u64()?;
        let left = (self.b.len() - self.at) / elem.max(1);
        if n > left as u64 {
            return Err(self.err(&format!("bad length {n}")));
        }
        Ok(n as usize)
    }
    pub fn f64s(&mut self) -> Result<Vec<f64>, FormatError> {
        let n = self.len(8)?;
        (0..n).map(|_| self.f64()).collect()
    }
    /// Reals that must all be finite.
    pub fn finite_f64s(&mut self, what: &str) -> Result<Vec<f64>, FormatError> {
        let n = self.len(8)?;
        (0..n).map(|_| self.finite(what)).collect()
    }
    pub fn bools(&mut self) -> Result<Vec<bool>, FormatError> {
        let n = self.len(1)?;
        (0..n).map(|_| self.bool()).collect()
    }
    /// Arrays of finite reals.
    pub fn finite_arrays<const N: usize>(&mut self, what: &str) -> Result<Vec<[f64; N]>, FormatError> {
        let n = self.len(8 * N)?;
        let mut v = Vec::with_capacity(n);
        for _ in 0..n {
            let mut a = [0.0; N];
            for x in a.iter_mut() {
                *x = self.finite(what)?;
            }
            v.push(a);
        }
        Ok(v)
    }
    pub fn blob(&mut self) -> Result<&'a [u8], FormatError> {
        let n = self.len(1)?;
        self.take(n)
    }
    /// Fails when bytes are left.
    pub fn end(&self) -> Result<(), FormatError> {
        if self.at == self.b.len() {
            Ok(())
        } else {
            Err(FormatError(format!(
                "{} trailing bytes after the serialised state",
                self.b.len() - self.at
            )))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_refusals() {
        let mut w = Writer::default();
        w.f64(0.1 + 0.2);
        w.bools(&[true, false]);
        w.arrays(&[[1.0, -0.0], [1e-300, 2.0]]);
        w.blob(b"abc");
        w.f64(f64::NAN);
        let b = w.0;
        let mut r = Reader::new(&b);
        assert_eq!(r.f64(), Ok(0.1 + 0.2));
        assert_eq!(r.bools(), Ok(vec![true, false]));
        assert_eq!(r.finite_arrays::<2>("a"), Ok(vec![[1.0, -0.0], [1e-300, 2.0]]));
        assert_eq!(r.blob(), Ok(&b"abc"[..]));
        assert!(r.finite("x").is_err(), "NaN refused");
        assert!(r.end().is_ok());
        // a huge length is refused before anything is allocated
        let mut w = Writer::default();
        w.u64(u64::MAX);
        assert!(Reader::new(&w.0).f64s().is_err());
        assert!(Reader::new(&[2]).bool().is_err());
        assert!(Reader::new(&[1, 2]).end().is_err());
    }
}

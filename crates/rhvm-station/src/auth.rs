//! Access control: two random tokens, one for viewers and one for
//! operators (who may also send control commands), compared in constant
//! time.

use std::fmt::Write as _;
use std::io::Read;

use crate::{Result, StationError};

/// What a token allows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Role {
    /// Watch video, metadata and evidence.
    Viewer,
    /// Everything a viewer may do, and send control commands.
    Operator,
}

/// The station's tokens.
#[derive(Clone, PartialEq, Eq)]
pub struct Tokens {
    viewer: String,
    operator: String,
}

impl std::fmt::Debug for Tokens {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Tokens { .. }")
    }
}

/// A random token: 128 bits from the operating system, as 32 hex digits.
///
/// # Errors
/// [`StationError::Io`] when `/dev/urandom` cannot be read.
pub fn random_token() -> Result<String> {
    let mut b = [0u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut b))
        .map_err(|e| StationError::io("read /dev/urandom", &e))?;
    let mut s = String::with_capacity(32);
    for x in b {
        let _ = write!(s, "{x:02x}");
    }
    Ok(s)
}

fn ct_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

impl Tokens {
    /// Given tokens (each at least 16 characters of `[A-Za-z0-9_-]`, and
    /// different).
    ///
    /// # Errors
    /// [`StationError::InvalidParameter`].
    pub fn new(viewer: impl Into<String>, operator: impl Into<String>) -> Result<Self> {
        let (viewer, operator) = (viewer.into(), operator.into());
        for (name, t) in [("viewer token", &viewer), ("operator token", &operator)] {
            if t.len() < 16 || !t.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_') {
                return Err(StationError::InvalidParameter {
                    name: "token",
                    reason: format!("the {name} needs ≥ 16 characters of [A-Za-z0-9_-]"),
                });
            }
        }
        if viewer == operator {
            return Err(StationError::InvalidParameter { name: "token", reason: "the two tokens are equal".into() });
        }
        Ok(Self { viewer, operator })
    }

    /// Two fresh random tokens.
    ///
    /// # Errors
    /// As [`random_token`].
    pub fn random() -> Result<Self> {
        Self::new(random_token()?, random_token()?)
    }

    /// The viewer token.
    #[must_use]
    pub fn viewer(&self) -> &str {
        &self.viewer
    }

    /// The operator token.
    #[must_use]
    pub fn operator(&self) -> &str {
        &self.operator
    }

    /// The role a presented token grants, if any.
    #[must_use]
    pub fn role(&self, presented: &str) -> Option<Role> {
        let p = presented.as_bytes();
        // Both comparisons always run.
        let op = ct_eq(p, self.operator.as_bytes());
        let vw = ct_eq(p, self.viewer.as_bytes());
        if op {
            Some(Role::Operator)
        } else if vw {
            Some(Role::Viewer)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roles() {
        let t = Tokens::random().unwrap();
        assert_eq!(t.viewer().len(), 32);
        assert_eq!(t.role(t.operator()), Some(Role::Operator));
        assert_eq!(t.role(t.viewer()), Some(Role::Viewer));
        assert_eq!(t.role(""), None);
        let mut bad = t.operator().to_string();
        bad.replace_range(0..1, if bad.starts_with('0') { "1" } else { "0" });
        assert_eq!(t.role(&bad), None);
        assert!(Tokens::new("short", "alsoshortbutlonger").is_err());
        assert!(Tokens::new("aaaaaaaaaaaaaaaa", "aaaaaaaaaaaaaaaa").is_err());
        assert!(Tokens::new("aaaaaaaaaaaaaaaa", "bbbbbbbbbbbbbbb/").is_err());
    }
}

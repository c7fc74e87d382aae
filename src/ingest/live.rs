//! Live MAVLink links.

use super::{OpenError, OpenOptions, Source};

const SCHEMES: &[&str] = &["tcp:", "tcpin:", "tcpout:", "udpin:", "udpout:", "serial:"];

/// Whether a source argument names a link rather than a file.
pub fn is_address(spec: &str) -> bool {
    SCHEMES.iter().any(|s| spec.starts_with(s))
}

pub fn open(spec: &str, _opts: &OpenOptions) -> Result<Box<dyn Source>, OpenError> {
    Err(OpenError::Address(format!(
        "{spec}: live links are not available in this build yet"
    )))
}

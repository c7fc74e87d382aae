//! Configuration-sized files (rules, manifests, models, themes, labels) are read whole, so
//! each kind has a size cap: a wrong path pointing at a 50 GB log, or a hostile file, is
//! refused with a clear message instead of exhausting memory. And the time stamp the
//! files radd makes (models, profiles) carry.

use std::io::{self, Read};
use std::path::Path;

/// Rules files, eval manifests, themes and the TUI config. The mined rules are ~50 KB.
pub const MAX_CONFIG_BYTES: u64 = 16 << 20;
/// Model files (the built-in one is under 1 MB; the training set is capped at a few
/// thousand rows per detector).
pub const MAX_MODEL_BYTES: u64 = 128 << 20;

/// Reads a UTF-8 file of at most `limit` bytes; `what` names the kind of file in the error.
/// The cap is checked on what is read, not only on the metadata, so a FIFO or a file that
/// grows while being read cannot get past it.
pub fn read_capped(path: &Path, limit: u64, what: &str) -> io::Result<String> {
    let f = std::fs::File::open(path)?;
    let too_big = |n: u64| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!(
                "{n} bytes is too large for {what} (limit {} MB); is this the right file?",
                limit >> 20
            ),
        )
    };
    if let Ok(meta) = f.metadata() {
        if meta.is_file() && meta.len() > limit {
            return Err(too_big(meta.len()));
        }
    }
    let mut bytes = Vec::new();
    f.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(too_big(bytes.len() as u64));
    }
    String::from_utf8(bytes).map_err(|e| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!(
                "{what} is not UTF-8 text (byte {})",
                e.utf8_error().valid_up_to()
            ),
        )
    })
}

/// `time` as RFC 3339 in UTC, to the second ("2026-12-23T19:31:44Z").
pub fn rfc3339_utc(time: std::time::SystemTime) -> String {
    let secs = time
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Howard Hinnant's civil_from_days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_a_file_over_the_cap_and_reads_one_at_it() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.toml");
        std::fs::write(&p, "x".repeat(1025)).unwrap();
        let e = read_capped(&p, 1024, "a rules file").unwrap_err();
        assert!(
            e.to_string()
                .contains("1025 bytes is too large for a rules file"),
            "{e}"
        );
        std::fs::write(&p, "x".repeat(1024)).unwrap();
        assert_eq!(read_capped(&p, 1024, "a rules file").unwrap().len(), 1024);
    }

    #[test]
    fn names_the_first_byte_that_is_not_utf8() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.toml");
        std::fs::write(&p, b"ok = 1\n\xff").unwrap();
        let e = read_capped(&p, 1024, "a rules file").unwrap_err();
        assert!(e.to_string().contains("byte 7"), "{e}");
    }
}

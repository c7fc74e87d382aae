//! Vehicle strings are untrusted: a STATUSTEXT can carry escape sequences that would
//! repaint or hijack an operator's terminal. Everything a vehicle or a file says passes
//! through [`sanitize`] before it is stored in a row, printed or drawn.

/// Removes control characters (C0, DEL, C1 — which covers ESC and CSI) and trailing NULs,
/// replaces them with nothing, and keeps every printable character.
pub fn sanitize(raw: &str) -> String {
    raw.chars()
        .filter(|c| !c.is_control())
        .collect::<String>()
        .trim_end()
        .to_string()
}

/// [`sanitize`] for messages of several lines (error reports, rule diagnostics): each line
/// is cleaned, the line breaks are kept. For text built from file paths and file contents
/// that is printed as a whole, such as the error `main` reports last.
pub fn sanitize_lines(raw: &str) -> String {
    raw.split('\n').map(sanitize).collect::<Vec<_>>().join("\n")
}

/// Decodes a fixed-size, NUL-padded byte field (MAVLink `char[N]`, DataFlash `Z`/`N`
/// strings) lossily and sanitises it.
pub fn sanitize_bytes(raw: &[u8]) -> String {
    let end = raw.iter().position(|&b| b == 0).unwrap_or(raw.len());
    sanitize(&String::from_utf8_lossy(&raw[..end]))
}

/// Where each line of a text starts, found once, so that many byte offsets (one per
/// rule of a 16 000-rule file) turn into line and column without rescanning the text.
#[derive(Debug, Clone)]
pub struct LineIndex<'a> {
    text: &'a str,
    starts: Vec<usize>,
}

impl<'a> LineIndex<'a> {
    pub fn new(text: &'a str) -> LineIndex<'a> {
        let mut starts = vec![0];
        starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        LineIndex { text, starts }
    }

    /// 1-based line and column (in characters) of a byte offset; an offset inside a
    /// character counts as that character, one past the end as the end.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let mut offset = offset.min(self.text.len());
        while !self.text.is_char_boundary(offset) {
            offset -= 1;
        }
        let line = self.starts.partition_point(|&s| s <= offset);
        let start = self.starts[line - 1];
        (line, self.text[start..offset].chars().count() + 1)
    }
}

/// [`LineIndex::line_col`] for a single offset.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    LineIndex::new(text).line_col(offset)
}

/// Control characters (C0, DEL, C1) in `s`: the byte offset and the character of each.
pub fn control_chars(s: &str) -> impl Iterator<Item = (usize, char)> + '_ {
    s.char_indices().filter(|(_, c)| c.is_control())
}

/// `n` and the noun that goes with it: "1 row", "2 rows", "0 flights".
pub fn count(n: u64, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

/// An error and its causes on one line, `outer: cause: cause`, as a report quotes it.
pub fn error_chain(err: &dyn std::error::Error) -> String {
    let mut out = err.to_string();
    let mut cause = err.source();
    while let Some(c) = cause {
        out.push_str(": ");
        out.push_str(&c.to_string());
        cause = c.source();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strips_escape_sequences_and_controls() {
        let evil = "PreArm: \x1b[2J\x1b]0;pwned\x07Gyro\r\n\u{9b}31m bad";
        let clean = sanitize(evil);
        assert!(!clean.chars().any(char::is_control), "{clean:?}");
        assert!(clean.starts_with("PreArm: "));
        assert!(clean.contains("Gyro"));
    }

    #[test]
    fn sanitize_lines_keeps_line_breaks_only() {
        let evil = "a.toml:1:2: bad\x1b]0;x\x07\r\n  b\x1b[31m.toml: worse\t";
        assert_eq!(
            sanitize_lines(evil),
            "a.toml:1:2: bad]0;x\n  b[31m.toml: worse"
        );
    }

    #[test]
    fn line_col_counts_characters_from_one() {
        let t = "a = 1\nbé = x\n";
        let idx = LineIndex::new(t);
        assert_eq!(idx.line_col(0), (1, 1));
        assert_eq!(idx.line_col(6), (2, 1));
        assert_eq!(idx.line_col(10), (2, 4));
        assert_eq!(idx.line_col(8), (2, 2), "inside é counts as é");
        assert_eq!(idx.line_col(999), (3, 1));
        assert_eq!(line_col(t, 5), (1, 6));
    }

    #[test]
    fn nul_padding_ends_the_string() {
        assert_eq!(
            sanitize_bytes(b"Arming motors\0\0\0garbage"),
            "Arming motors"
        );
    }
}

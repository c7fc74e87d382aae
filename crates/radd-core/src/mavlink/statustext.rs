//! STATUSTEXT as radd sends it: the one-line alert text a ground station shows, and its
//! split into MAVLink 2 chunks when it is longer than one message holds.

use mavlink::dialects::ardupilotmega::{MavSeverity, STATUSTEXT_DATA};

use crate::judge::severity::Severity;
use crate::judge::window::{Alert, AlertState, top_reason};

/// STATUSTEXT's text field, in bytes.
pub const STATUSTEXT_LEN: usize = 50;
/// A longer text is cut to this many chunks: an alert is a headline, not a report, and a
/// telemetry radio is slow.
pub const MAX_CHUNKS: usize = 4;
/// The text a ground station shows, one message of at most [`STATUSTEXT_LEN`] bytes: the
/// alert's first reason in words, e.g. `radd: motor 1 at 100 % output, lowest 52 %` and
/// `radd: clear 26s: motor 1 at 100 % output, lowest 52 %` (the severity travels in the
/// message's own field). An alert without a summary names its most frequent reason and
/// phase, e.g. `radd: ALERT on-mission.throttle +3 ON MISSION`. Printable ASCII only:
/// rule ids come from rules files anyone may write, and ground stations differ on UTF-8.
pub fn statustext_text(alert: &Alert, state: AlertState) -> String {
    let text = match alert.summary.first() {
        Some(reason) => match (state, alert.end) {
            _ if state.sounds() => format!("radd: {reason}"),
            (_, Some(end)) => format!("radd: clear {:.0}s: {reason}", end - alert.start),
            _ => format!("radd: open: {reason}"),
        },
        None => {
            let top = top_reason(&alert.reasons).unwrap_or("anomaly");
            let others = alert.reasons.len().saturating_sub(1);
            let more = if others > 0 && state.sounds() {
                format!(" +{others}")
            } else {
                String::new()
            };
            let phase = alert.phases.first().map_or("", |p| p.name());
            match (state, alert.end) {
                _ if state.sounds() => format!("radd: ALERT {top}{more} {phase}"),
                (_, Some(end)) => format!("radd: clear {top} {phase} {:.0}s", end - alert.start),
                _ => format!("radd: open {top} {phase}"),
            }
        }
    };
    let mut text = ascii(&crate::text::sanitize(&text));
    text.truncate(STATUSTEXT_LEN);
    text
}

/// Printable ASCII: the units a summary uses spelt out, anything else a `?`.
fn ascii(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '°' => out.push_str("deg"),
            'µ' => out.push('u'),
            '—' | '–' => out.push('-'),
            c if c.is_ascii_graphic() || c == ' ' => out.push(c),
            _ => out.push('?'),
        }
    }
    out
}

/// Splits `text` into STATUSTEXT messages. One that fits is sent alone with `id` 0 (shown
/// at once); a longer one goes out as chunks sharing `id` with `chunk_seq` 0, 1, …, the
/// last holding a NUL, which is what marks the end (an empty chunk follows an exact
/// multiple of 50).
pub fn statustext_chunks(text: &str, severity: MavSeverity, id: u16) -> Vec<STATUSTEXT_DATA> {
    let bytes = text.as_bytes();
    let make = |part: &[u8], id: u16, seq: usize| {
        let mut buf = [0u8; STATUSTEXT_LEN];
        buf[..part.len()].copy_from_slice(part);
        STATUSTEXT_DATA {
            severity,
            text: buf.into(),
            id,
            chunk_seq: seq as u8,
        }
    };
    if bytes.len() <= STATUSTEXT_LEN {
        return vec![make(bytes, 0, 0)];
    }
    let limit = STATUSTEXT_LEN * MAX_CHUNKS - 1;
    let bytes = &bytes[..bytes.len().min(limit)];
    let mut out: Vec<STATUSTEXT_DATA> = bytes
        .chunks(STATUSTEXT_LEN)
        .enumerate()
        .map(|(i, c)| make(c, id, i))
        .collect();
    if bytes.len() % STATUSTEXT_LEN == 0 {
        out.push(make(&[], id, out.len()));
    }
    out
}

/// The STATUSTEXT severity a ground station files a finding of `severity` under.
pub fn mav_severity(severity: Severity) -> MavSeverity {
    match severity {
        Severity::Info => MavSeverity::MAV_SEVERITY_INFO,
        Severity::Warning => MavSeverity::MAV_SEVERITY_WARNING,
        Severity::Critical => MavSeverity::MAV_SEVERITY_CRITICAL,
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;
    use crate::telemetry::row::Phase;

    fn alert(reasons: &[(&str, usize)], end: Option<f64>) -> Alert {
        Alert {
            kind: crate::judge::window::AlertKind::Window,
            severity: Severity::Warning,
            escalated: None,
            start: 80.0,
            end,
            onset: 78.0,
            phases: vec![Phase::OnMission, Phase::Landing],
            reasons: reasons.iter().map(|(r, n)| (r.to_string(), *n)).collect(),
            rows: 3,
            summary: Vec::new(),
            autopilot: Vec::new(),
        }
    }

    #[test]
    fn the_top_reason_is_the_most_frequent_then_a_rule_then_by_name() {
        let a = alert(
            &[("DBSCAN", 1), ("on-mission.throttle", 1), ("LOF", 1)],
            None,
        );
        assert_eq!(top_reason(&a.reasons), Some("on-mission.throttle"));
        let b = alert(&[("DBSCAN", 5), ("on-mission.throttle", 1)], None);
        assert_eq!(top_reason(&b.reasons), Some("DBSCAN"));
        assert_eq!(top_reason(&BTreeMap::new()), None);
    }

    #[test]
    fn texts_name_the_reason_and_the_phase_and_fit() {
        let a = alert(&[("on-mission.throttle", 2), ("k-means", 1)], Some(106.0));
        assert_eq!(
            statustext_text(&a, AlertState::Raised),
            "radd: ALERT on-mission.throttle +1 ON MISSION"
        );
        assert_eq!(
            statustext_text(&a, AlertState::Cleared),
            "radd: clear on-mission.throttle ON MISSION 26s"
        );
        assert!(statustext_text(&a, AlertState::Raised).len() <= STATUSTEXT_LEN);
    }

    #[test]
    fn a_summary_goes_out_as_its_first_reason_in_one_message() {
        let mut a = alert(&[("multirotor.roll-tracking", 3)], Some(106.0));
        a.summary = vec![
            "roll 64° against 7° commanded while the motors are saturated".into(),
            "motor 1 at 95 % output, lowest 15 %".into(),
        ];
        let raised = statustext_text(&a, AlertState::Raised);
        assert_eq!(raised, "radd: roll 64deg against 7deg commanded while the ");
        assert_eq!(raised.len(), STATUSTEXT_LEN);
        // Turned more serious, it is news told the same way, at its new severity.
        assert_eq!(statustext_text(&a, AlertState::Escalated), raised);
        assert!(
            statustext_text(&a, AlertState::Cleared).starts_with("radd: clear 26s: roll 64deg")
        );
    }

    #[test]
    fn hostile_rule_ids_are_made_printable_ascii() {
        let a = alert(&[("evil\x1b[2J\u{9b}é", 1)], None);
        let t = statustext_text(&a, AlertState::Raised);
        assert!(t.bytes().all(|b| (0x20..0x7f).contains(&b)), "{t:?}");
        assert!(t.contains("evil[2J?"), "{t:?}");
    }

    fn text_of(c: &STATUSTEXT_DATA) -> Vec<u8> {
        let b: [u8; 50] = c.text.into();
        b.to_vec()
    }

    #[test]
    fn short_text_is_one_message_with_id_zero() {
        let c = statustext_chunks("radd: ALERT x", MavSeverity::MAV_SEVERITY_WARNING, 7);
        assert_eq!(c.len(), 1);
        assert_eq!((c[0].id, c[0].chunk_seq), (0, 0));
        assert_eq!(&text_of(&c[0])[..13], b"radd: ALERT x");
        assert_eq!(text_of(&c[0])[13], 0);
        // Exactly 50 fits without a terminator.
        let c = statustext_chunks(&"x".repeat(50), MavSeverity::MAV_SEVERITY_INFO, 7);
        assert_eq!((c.len(), c[0].id), (1, 0));
    }

    #[test]
    fn long_text_is_chunked_and_reassembles() {
        let text: String = (0..120).map(|i| (b'a' + (i % 26) as u8) as char).collect();
        let c = statustext_chunks(&text, MavSeverity::MAV_SEVERITY_WARNING, 9);
        assert_eq!(c.len(), 3);
        assert!(c.iter().all(|m| m.id == 9));
        assert_eq!(c.iter().map(|m| m.chunk_seq).collect::<Vec<_>>(), [0, 1, 2]);
        let mut joined: Vec<u8> = c.iter().flat_map(text_of).collect();
        joined.retain(|&b| b != 0);
        assert_eq!(joined, text.as_bytes());
        // An exact multiple of 50 needs an empty last chunk to mark the end.
        let c = statustext_chunks(&"y".repeat(100), MavSeverity::MAV_SEVERITY_INFO, 3);
        assert_eq!(c.len(), 3);
        assert!(text_of(&c[2]).iter().all(|&b| b == 0));
        // And a huge one is cut, still ending in a NUL.
        let c = statustext_chunks(&"z".repeat(5000), MavSeverity::MAV_SEVERITY_INFO, 3);
        assert_eq!(c.len(), MAX_CHUNKS);
        assert_eq!(*text_of(&c[MAX_CHUNKS - 1]).last().unwrap(), 0);
    }
}

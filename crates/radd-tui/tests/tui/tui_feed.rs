//! The reading thread between a source and the screen.

use crate::common;

use std::time::Duration;

use radd_core::StopToken;
use radd_core::judge::matrix::{Cell, Decision, Judged, Pace};
use radd_core::source::{self, OpenOptions};
use radd_core::stream::RowStream;
use radd_core::telemetry::AssemblerConfig;
use radd_tui::{Feed, judge_source};

#[test]
fn every_row_arrives_judged_in_order_then_the_end() {
    let path = common::fixtures().join("sitl/motor_failure_crash_01.tlog");
    let expected = common::rows_of(&path);
    let source = source::open_file(&path, &OpenOptions::default()).unwrap();
    let stream = RowStream::new(source, AssemblerConfig::default());
    let mut judged = 0usize;
    let rx = judge_source(stream, StopToken::new(), move |row| {
        judged += 1;
        Judged {
            decision: Decision {
                cell: if judged % 2 == 0 {
                    Cell::Normal
                } else {
                    Cell::NotJudged
                },
                violations: vec![],
                rules_checked: judged,
                rules_not_checked: 0,
                votes: vec![],
                ensemble_anomalous: false,
                not_scored: None,
                most_unusual: None,
                pace: Pace::EveryRow,
            },
            row,
        }
    });
    let mut rows = Vec::new();
    let mut end = None;
    while let Ok(f) = rx.recv_timeout(Duration::from_secs(10)) {
        match f {
            Feed::Row(j) => rows.push(*j),
            Feed::Link(_) | Feed::Vehicle(_) | Feed::Silence(..) | Feed::Model(_) => {}
            Feed::End(how) => {
                end = Some(how);
                break;
            }
        }
    }
    let how = end.expect("the feed ends");
    assert!(how.contains(&format!("{} rows", expected.len())), "{how}");
    assert_eq!(rows.len(), expected.len());
    for (i, (j, r)) in rows.iter().zip(&expected).enumerate() {
        assert_eq!(j.row.t, r.t);
        assert_eq!(j.row.phase, r.phase);
        assert_eq!(
            j.decision.rules_checked,
            i + 1,
            "judged once each, in order"
        );
    }
}

/// A judge whose `set_vehicle` answers with a line, as one holding a profile does when the
/// vehicle does not match it.
struct SaysOnce {
    said: bool,
}

impl radd_tui::RowJudge for SaysOnce {
    fn judge(&mut self, row: radd_core::telemetry::Row) -> Judged {
        radd_core::judge::engine::Judge::with(radd_core::judge::rules::RuleSet::builtin(), None)
            .judge(row)
    }

    fn set_vehicle(&mut self, v: &radd_core::vehicle::Vehicle) -> Option<String> {
        let first = !self.said;
        self.said = true;
        first.then(|| format!("set aside for {}", v.describe()))
    }
}

#[test]
fn a_line_from_the_judge_on_the_vehicle_reaches_the_screen_before_the_rows_it_concerns() {
    let path = common::fixtures().join("sitl-frames/f_hexa_normal_01.tlog");
    let source = source::open_file(&path, &OpenOptions::default()).unwrap();
    let stream = RowStream::new(source, AssemblerConfig::default());
    let rx = judge_source(stream, StopToken::new(), SaysOnce { said: false });
    let mut before_line = 0;
    let mut lines = Vec::new();
    while let Ok(f) = rx.recv_timeout(Duration::from_secs(10)) {
        match f {
            Feed::Row(j) => {
                if lines.is_empty() {
                    before_line += 1;
                }
                // No ensemble was given: no votes, and the reason says what to do.
                assert!(j.decision.votes.is_empty());
                assert_eq!(
                    j.decision.not_scored.as_deref(),
                    Some(radd_core::judge::engine::NO_ENSEMBLE)
                );
            }
            Feed::Link(radd_tui::Link::Problem(p)) if p.starts_with("set aside") => lines.push(p),
            Feed::Link(_) | Feed::Vehicle(_) | Feed::Silence(..) | Feed::Model(_) => {}
            Feed::End(_) => break,
        }
    }
    assert_eq!(lines.len(), 1, "{lines:?}");
    assert!(lines[0].contains("6 motors"), "{}", lines[0]);
    assert_eq!(before_line, 0, "the line came after {before_line} rows");
}

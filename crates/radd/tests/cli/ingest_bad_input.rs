//! Bad input through the real binary: a clear message naming the file and where, every
//! valid row kept, and a non-zero exit only when nothing could be read.

use crate::common;

use std::path::Path;
use std::process::Output;

use common::fixtures;

fn radd_rows(path: &Path) -> Output {
    crate::radd()
        .args(["rows", "--format", "jsonl"])
        .arg(path)
        .output()
        .expect("run radd")
}

fn row_times(out: &Output) -> Vec<f64> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).expect("json row")["t"]
                .as_f64()
                .expect("t")
        })
        .collect()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Byte offsets where the tlog's records start, found by reading it cleanly.
fn record_starts(bytes: &[u8]) -> Vec<usize> {
    let mut starts = Vec::new();
    let mut pos = 0;
    while pos + 9 < bytes.len() {
        starts.push(pos);
        let len = match bytes[pos + 8] {
            0xFE => 6 + bytes[pos + 9] as usize + 2,
            0xFD => {
                10 + bytes[pos + 9] as usize + 2 + if bytes[pos + 10] & 1 != 0 { 13 } else { 0 }
            }
            other => panic!("fixture not clean at {pos}: {other:#x}"),
        };
        pos += 8 + len;
    }
    starts
}

fn clean_rows() -> Vec<f64> {
    row_times(&radd_rows(&fixtures().join("sitl/normal_01.tlog")))
}

#[test]
fn truncated_tlog_keeps_every_whole_record() {
    let bytes = std::fs::read(fixtures().join("sitl/normal_01.tlog")).expect("fixture");
    let starts = record_starts(&bytes);
    // Cut inside a record about two thirds in.
    let cut = starts[starts.len() * 2 / 3] + 5;
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("cut.tlog");
    std::fs::write(&path, &bytes[..cut]).expect("write");
    let out = radd_rows(&path);
    assert!(
        out.status.success(),
        "rows were read, so exit 0: {}",
        stderr(&out)
    );
    let err = stderr(&out);
    assert!(
        err.contains("cut.tlog")
            && err.contains(&format!("byte {}", cut - 5))
            && err.contains("truncated"),
        "{err}"
    );
    let rows = row_times(&out);
    let clean = clean_rows();
    assert!(
        rows.len() > clean.len() / 2 && rows.len() < clean.len(),
        "{} rows of {}",
        rows.len(),
        clean.len()
    );
    assert_eq!(
        rows[..rows.len() - 1],
        clean[..rows.len() - 1],
        "rows before the cut are unchanged"
    );
}

#[test]
fn random_bytes_spliced_in_are_skipped_and_reported() {
    let bytes = std::fs::read(fixtures().join("sitl/normal_01.tlog")).expect("fixture");
    let starts = record_starts(&bytes);
    let at = starts[starts.len() / 2];
    // Junk that contains frame-start bytes, so resynchronisation has to check CRCs.
    let junk: Vec<u8> = (0..3000u32)
        .map(|i| {
            if i % 97 == 0 {
                0xFD
            } else {
                (i.wrapping_mul(2_654_435_761) >> 13) as u8
            }
        })
        .collect();
    let mut spliced = bytes[..at].to_vec();
    spliced.extend_from_slice(&junk);
    spliced.extend_from_slice(&bytes[at..]);
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("spliced.tlog");
    std::fs::write(&path, &spliced).expect("write");
    let out = radd_rows(&path);
    assert!(out.status.success());
    let err = stderr(&out);
    assert!(
        err.contains("spliced.tlog")
            && err.contains(&format!("byte {at}"))
            && err.contains("skipped 3000 bytes"),
        "{err}"
    );
    assert_eq!(
        row_times(&out),
        clean_rows(),
        "every record around the junk is kept"
    );
    assert!(err.contains("22506 frames"), "no frame lost: {err}");
}

#[test]
fn empty_file_is_an_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("empty.tlog");
    std::fs::write(&path, b"").expect("write");
    let out = radd_rows(&path);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert!(err.contains("empty.tlog") && err.contains("empty"), "{err}");
    assert!(out.stdout.is_empty());
}

#[test]
fn a_missing_log_rules_model_or_profile_is_named_with_its_cause_said_once() {
    let log = fixtures().join("sitl/normal_05.tlog");
    let missing = Path::new("no-such-file.json");
    for flag in ["", "--rules", "--model", "--profile"] {
        let mut cmd = crate::radd();
        cmd.arg("check");
        if flag.is_empty() {
            cmd.arg(missing);
        } else {
            cmd.arg(&log).arg(flag).arg(missing);
        }
        let out = cmd.output().expect("run radd");
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{flag}: {err}");
        assert!(err.contains("no-such-file.json"), "{flag}: {err}");
        assert_eq!(
            err.matches("No such file or directory").count(),
            1,
            "{flag}: {err}"
        );
    }
}

#[test]
fn a_file_that_is_not_a_log_is_an_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("notes.txt");
    std::fs::write(&path, "Dear diary, today the drone flew.\n").expect("write");
    let out = radd_rows(&path);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert!(
        err.contains("notes.txt") && err.contains("not a telemetry log"),
        "{err}"
    );
}

#[test]
fn binary_junk_named_tlog_reads_nothing_and_fails() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("junk.tlog");
    let junk: Vec<u8> = (0..50_000u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 11) as u8)
        .collect();
    std::fs::write(&path, junk).expect("write");
    let out = radd_rows(&path);
    assert_eq!(out.status.code(), Some(2), "nothing could be read");
    let err = stderr(&out);
    assert!(err.contains("junk.tlog") && err.contains("byte 0"), "{err}");
}

#[test]
fn csv_with_missing_and_garbled_columns() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("paper.csv");
    // The paper's schema, cut down: no pitch, an unknown column, a garbled roll on line 3,
    // a short row on line 4.
    let text = "time_stamp,roll,yaw,MODE,throttle,xacc,PHASE\n\
                10:00:00,0.01,1.5,AUTO,40,3,ON MISSION\n\
                10:00:01,abc,1.6,AUTO,41,3,ON MISSION\n\
                10:00:02,0.02,1.7\n\
                10:00:03,0.03,1.8,RTL,35,3,RETURN TO ORIGIN\n";
    std::fs::write(&path, text).expect("write");
    let out = radd_rows(&path);
    assert!(out.status.success(), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(
        err.contains("paper.csv: line 1") && err.contains("xacc"),
        "unknown column named: {err}"
    );
    assert!(
        err.contains("paper.csv: line 3")
            && err.contains("column 2 (roll)")
            && err.contains("`abc`"),
        "{err}"
    );
    assert!(
        err.contains("paper.csv: line 4") && err.contains("3 values where the header has 7"),
        "{err}"
    );
    let rows: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect();
    assert_eq!(rows.len(), 4, "every row kept");
    assert_eq!(
        rows.iter()
            .map(|r| r["t"].as_f64().unwrap())
            .collect::<Vec<_>>(),
        vec![0.0, 1.0, 2.0, 3.0]
    );
    assert!(
        rows[1]["values"].get("roll").is_none(),
        "garbled value left missing"
    );
    assert_eq!(
        rows[1]["values"]["yaw"], 1.6,
        "rest of the garbled row kept"
    );
    assert!(
        rows[0]["values"].get("pitch").is_none(),
        "absent column stays missing"
    );
    assert_eq!(rows[0]["phase"], "ON MISSION");
    assert_eq!(rows[3]["phase"], "RETURN TO ORIGIN");
    assert_eq!(rows[3]["mode"], "RTL");
}

#[test]
fn rows_written_as_csv_read_back_the_same() {
    let dir = tempfile::tempdir().expect("tempdir");
    let csv_path = dir.path().join("rows.csv");
    let out = crate::radd()
        .args(["rows", "--format", "csv"])
        .arg(fixtures().join("sitl/normal_03.tlog"))
        .output()
        .expect("run");
    std::fs::write(&csv_path, &out.stdout).expect("write");
    let from_tlog: Vec<serde_json::Value> =
        String::from_utf8_lossy(&radd_rows(&fixtures().join("sitl/normal_03.tlog")).stdout)
            .lines()
            .map(|l| serde_json::from_str(l).expect("json"))
            .collect();
    let back = radd_rows(&csv_path);
    assert!(back.status.success(), "{}", stderr(&back));
    let from_csv: Vec<serde_json::Value> = String::from_utf8_lossy(&back.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect();
    assert_eq!(from_csv.len(), from_tlog.len());
    let first_t = from_tlog[0]["t"].as_f64().unwrap();
    for (a, b) in from_tlog.iter().zip(&from_csv) {
        assert_eq!(
            a["values"], b["values"],
            "values survive the round trip at t={}",
            a["t"]
        );
        assert_eq!(a["phase"], b["phase"]);
        assert_eq!(a["t"].as_f64().unwrap() - first_t, b["t"].as_f64().unwrap());
    }
}

#[test]
fn csv_line_of_10_mb_is_skipped_and_the_rows_around_it_kept() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("long.csv");
    let mut text = String::from("time_stamp,roll,pitch\n10:00:00,0.01,0.02\n10:00:01,");
    text.push_str(&"9".repeat(10 * 1024 * 1024));
    text.push_str(",0.02\n10:00:02,0.03,0.04\n");
    std::fs::write(&path, text).expect("write");
    let out = radd_rows(&path);
    assert!(out.status.success(), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(
        err.contains("long.csv: line 3") && err.contains("too long"),
        "{err}"
    );
    let rows: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect();
    assert_eq!(rows.len(), 2, "the rows before and after are kept");
    assert_eq!(rows[1]["values"]["roll"], 0.03);
}

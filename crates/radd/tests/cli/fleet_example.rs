//! The fleet example of docs/guide/fleet.md, run as written: GNU parallel hands chunks of
//! logs to `radd check --per-log`, DuckDB gathers the JSON lines into the fleet's tables
//! and Parquet files, and the Kubernetes Job reads as a Job that runs radd.

use std::process::Command;

use crate::common;

#[test]
fn gnu_parallel_judges_the_logs_and_duckdb_reports_the_fleet() {
    if !common::require(common::Tool::GnuParallel) || !common::require(common::Tool::FleetPython) {
        return;
    }
    let work = tempfile::tempdir().expect("tempdir");
    let junk = work.path().join("junk.tlog");
    std::fs::write(&junk, [0x42u8; 2048]).expect("write");
    let logs = [
        common::at("fixtures/sitl/motor_failure_crash_01.tlog"),
        common::at("fixtures/sitl/normal_01.tlog"),
        junk.clone(),
        common::at("fixtures/sitl/baro_failure_01.tlog"),
    ];
    let list = logs
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join("\n");
    let mut judge = Command::new(common::at("examples/fleet/judge-logs.sh"))
        .arg("out")
        .current_dir(work.path())
        .env("RADD", env!("CARGO_BIN_EXE_radd"))
        .env("LOGS_PER_JOB", "3")
        .stdin(std::process::Stdio::piped())
        .spawn()
        .expect("the script runs");
    std::io::Write::write_all(judge.stdin.as_mut().expect("stdin"), list.as_bytes())
        .expect("the list of logs");
    let status = judge.wait().expect("the script ends");
    // The chunk with the unreadable log fails its job; GNU parallel says how many did.
    assert_eq!(status.code(), Some(1), "one failed job");
    let joblog = std::fs::read_to_string(work.path().join("out/joblog")).expect("joblog");
    let exits: Vec<&str> = joblog
        .lines()
        .skip(1)
        .filter_map(|l| l.split('\t').nth(6))
        .collect();
    assert_eq!(exits.len(), 2, "4 logs, 3 a job: {joblog}");
    assert!(exits.contains(&"2") && exits.contains(&"0"), "{joblog}");

    let report = Command::new("python3")
        .arg("-c")
        .arg(
            "import duckdb, sys\n\
             con = duckdb.connect()\n\
             con.execute(open(sys.argv[1]).read())\n\
             for r in con.execute('SELECT file, exit, alerts FROM logs ORDER BY file').fetchall(): print('log', *r, sep='\\t')\n\
             for r in con.execute('SELECT file, severity, summary FROM alerts ORDER BY file').fetchall(): print('alert', *r, sep='\\t')\n",
        )
        .arg(common::at("examples/fleet/fleet-report.sql"))
        .current_dir(work.path())
        .output()
        .expect("python3 runs");
    let text = String::from_utf8_lossy(&report.stdout);
    assert!(
        report.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&report.stderr)
    );
    let logs_seen: Vec<&str> = text.lines().filter(|l| l.starts_with("log\t")).collect();
    assert_eq!(logs_seen.len(), 4, "{text}");
    assert!(
        logs_seen.iter().any(|l| l.contains("junk.tlog\t2\t0")),
        "the unreadable log is in the report with exit 2: {text}"
    );
    assert!(
        text.lines().any(|l| l.starts_with("alert\t")
            && l.contains("motor_failure_crash_01")
            && l.contains("\tcritical\t")),
        "{text}"
    );
    for table in ["logs", "alerts"] {
        let parquet = work.path().join(format!("out/{table}.parquet"));
        let bytes = std::fs::read(&parquet).expect("parquet written");
        assert!(
            bytes.starts_with(b"PAR1") && bytes.ends_with(b"PAR1"),
            "{table}"
        );
    }
}

#[test]
fn the_kubernetes_job_runs_radd_per_log_as_an_indexed_job() {
    if !common::require(common::Tool::FleetPython) {
        return;
    }
    let out = Command::new("python3")
        .arg("-c")
        .arg(
            "import yaml, sys\n\
             job = yaml.safe_load(open(sys.argv[1]))\n\
             spec = job['spec']\n\
             c = spec['template']['spec']['containers'][0]\n\
             print(job['kind'], spec['completionMode'], spec['template']['spec']['restartPolicy'])\n\
             print(spec['podFailurePolicy']['rules'][0]['onExitCodes']['values'])\n\
             print(' '.join(c['command'] + c['args']).replace(chr(10), ' '))\n",
        )
        .arg(common::at("examples/fleet/k8s-indexed-job.yaml"))
        .output()
        .expect("python3 runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "Job Indexed Never");
    assert_eq!(
        lines[1], "[2]",
        "an unreadable log fails the Job, not retried"
    );
    assert!(lines[2].contains("radd check --per-log"), "{}", lines[2]);
    assert!(lines[2].contains("JOB_COMPLETION_INDEX"), "{}", lines[2]);
}

//! The real binary in a real terminal: tmux runs `radd view` / `radd tail`, keys are sent
//! with `send-keys`, the screen is read back with `capture-pane`.
//!
//! Skipped (with a message) when tmux is not installed.

use crate::common;

use std::process::Command;
use std::time::{Duration, Instant};

use radd_tui::format::fmt_t;

fn have_tmux() -> bool {
    common::require(common::Tool::Tmux)
}

/// A detached tmux session, killed when dropped.
struct Session {
    name: String,
}

impl Session {
    fn start(tag: &str, command: &str) -> Session {
        Session::start_sized(tag, command, 100, 30)
    }

    fn start_sized(tag: &str, command: &str, width: u16, height: u16) -> Session {
        let name = format!("radd-test-{}-{tag}", std::process::id());
        let (w, h) = (width.to_string(), height.to_string());
        // A session ending as the last one stops the tmux server, and a session being
        // made at that moment fails ("server exited unexpectedly"): try again.
        let mut ok = false;
        for _ in 0..3 {
            let st = Command::new("tmux")
                .args(["new-session", "-d", "-x", &w, "-y", &h, "-s", &name])
                .arg(command)
                .env_remove("NO_COLOR")
                .env_remove("RADD_THEME")
                .status()
                .expect("tmux runs");
            ok = st.success();
            if ok {
                break;
            }
            std::thread::sleep(Duration::from_millis(300));
        }
        assert!(ok, "tmux new-session");
        Session { name }
    }

    fn keys(&self, keys: &[&str]) {
        for k in keys {
            let st = Command::new("tmux")
                .args(["send-keys", "-t", &self.name, k])
                .status()
                .expect("send-keys");
            assert!(st.success());
            // One key at a time, as a person types: each gets its own frame.
            std::thread::sleep(Duration::from_millis(150));
        }
    }

    fn capture(&self) -> String {
        let out = Command::new("tmux")
            .args(["capture-pane", "-p", "-t", &self.name])
            .output()
            .expect("capture-pane");
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    fn display(&self, format: &str) -> String {
        let out = Command::new("tmux")
            .args(["display-message", "-p", "-t", &self.name, format])
            .output()
            .expect("display-message");
        String::from_utf8_lossy(&out.stdout).trim().to_string()
    }

    /// Waits until radd has exited and the shell has reported the terminal mode after it.
    fn wait_exit(&self) -> String {
        self.wait_for("radd to exit", |s| {
            s.contains("radd-exit=") && s.contains("tty-")
        })
    }

    /// `:TIME` Enter, as a person types it; waits until the row of that time is selected
    /// and returns the screen.
    fn go_to(&self, t: &str) -> String {
        self.keys(&[":"]);
        for c in t.chars() {
            self.keys(&[&c.to_string()]);
        }
        self.keys(&["Enter"]);
        self.wait_for(&format!(":{t} to select its row"), |scr| {
            scr.lines()
                .find(|l| l.starts_with('▶'))
                .is_some_and(|l| l.contains(t))
        })
    }

    /// Waits until the screen satisfies `pred`; returns the screen.
    fn wait_for(&self, what: &str, pred: impl Fn(&str) -> bool) -> String {
        let t0 = Instant::now();
        loop {
            let s = self.capture();
            if pred(&s) {
                return s;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(20),
                "timed out waiting for {what}; screen:\n{s}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        let _ = Command::new("tmux")
            .args(["kill-session", "-t", &self.name])
            .status();
    }
}

/// The command line a session runs: radd, then its exit status and whether the terminal
/// is back in canonical (cooked) mode, then a pause so the screen can be read.
fn shell(radd_args: &str) -> String {
    format!(
        "sh -c '{} {radd_args}; echo radd-exit=$?; stty -a | tr \" \" \"\\n\" | grep -x -- \"-*icanon\" | sed s/^/tty-/; sleep 60'",
        env!("CARGO_BIN_EXE_radd")
    )
}

fn selected_line(screen: &str) -> &str {
    screen
        .lines()
        .find(|l| l.starts_with('▶'))
        .unwrap_or_else(|| panic!("no selected row on screen:\n{screen}"))
}

#[test]
#[ignore = "needs tmux"]
fn view_a_fault_flight_keys_and_clean_exit() {
    if !have_tmux() {
        return;
    }
    let fixture = common::fixtures().join("sitl/motor_failure_crash_01.tlog");
    let rows = common::rows_at(&fixture, radd_core::telemetry::DEFAULT_RATE_HZ);
    let last = fmt_t(rows.last().expect("rows").t);
    let s = Session::start("view", &shell(&format!("view {}", fixture.display())));
    let screen = s.wait_for("the log to load", |s| s.contains("end of log"));
    assert!(screen.contains("radd view"), "{screen}");
    assert!(screen.contains(&format!("{} rows", rows.len())), "{screen}");
    assert_eq!(
        s.display("#{alternate_on}"),
        "1",
        "TUI on the alternate screen"
    );

    // G: the last row of the flight is selected.
    s.keys(&["G"]);
    s.wait_for(&format!("G to select the last row, {last}"), |scr| {
        scr.lines()
            .find(|l| l.starts_with('▶'))
            .is_some_and(|l| l.contains(&last))
    });

    // e: the next anomalous row (backwards from the end: E; forwards from the top: e).
    let first = fmt_t(rows[0].t);
    s.keys(&["g"]);
    s.wait_for("g to select the first row", |scr| {
        scr.lines()
            .find(|l| l.starts_with('▶'))
            .is_some_and(|l| l.contains(&first))
    });
    s.keys(&["e"]);
    let screen = s.wait_for("e to select an anomalous row", |scr| {
        scr.lines().find(|l| l.starts_with('▶')).is_some_and(|l| {
            l.contains("R rule") || l.contains("! both") || l.contains("E ensemble")
        })
    });
    let sel = selected_line(&screen);
    assert!(
        sel.contains("R rule") || sel.contains("! both") || sel.contains("E ensemble"),
        "e selects an anomalous row:\n{screen}"
    );
    if sel.contains("R rule") || sel.contains("! both") {
        assert!(
            screen.contains("broken rules ("),
            "its broken rules are listed:\n{screen}"
        );
    }

    // ]: the threshold moves up one step, and the slider with it.
    let before = s.capture();
    assert!(
        before.contains("threshold") && before.contains(" 0.60 "),
        "{before}"
    );
    let knob = |scr: &str| {
        scr.lines()
            .find(|l| l.contains("window 10 rows"))
            .and_then(|l| l.chars().position(|c| c == '●'))
    };
    let k0 = knob(&before).expect("slider knob");
    s.keys(&["]"]);
    let after = s.wait_for("the threshold to rise to 0.65", |scr| {
        scr.contains(" 0.65 ")
    });
    let k1 = knob(&after).expect("slider knob");
    assert!(k1 > k0, "knob moved right: {k0} -> {k1}");

    // ?: the help overlay.
    s.keys(&["?"]);
    s.wait_for("the help overlay", |scr| {
        scr.contains("radd keys") && scr.contains("next / previous alert")
    });

    // q closes the overlay, not radd; q again quits: clean exit, terminal restored.
    s.keys(&["q"]);
    s.wait_for("q to close the help", |scr| {
        !scr.contains("radd keys") && scr.contains("radd view")
    });
    s.keys(&["q"]);
    let screen = s.wait_exit();
    assert!(screen.contains("radd-exit=0"), "{screen}");
    assert!(
        screen.contains("tty-icanon"),
        "canonical mode is back:\n{screen}"
    );
    assert!(!screen.contains("radd keys"), "the TUI screen is gone");
    assert_eq!(s.display("#{alternate_on}"), "0", "alternate screen left");
}

#[test]
#[ignore = "needs tmux"]
fn ctrl_c_restores_the_terminal() {
    if !have_tmux() {
        return;
    }
    let fixture = common::fixtures().join("sitl/normal_01.tlog");
    let s = Session::start("ctrlc", &shell(&format!("view {}", fixture.display())));
    s.wait_for("the log to load", |s| s.contains("end of log"));
    s.keys(&["C-c"]);
    let screen = s.wait_exit();
    assert!(screen.contains("radd-exit=0"), "{screen}");
    assert!(screen.contains("tty-icanon"), "{screen}");
    assert_eq!(s.display("#{alternate_on}"), "0");
}

#[test]
#[ignore = "needs tmux"]
fn demo_opens_the_bundled_flight_from_any_directory() {
    if !have_tmux() {
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let cmd = format!("cd {} && {}", dir.path().display(), shell("demo"));
    let s = Session::start("demo", &format!("sh -c '{}'", cmd.replace('\'', "'\\''")));
    let screen = s.wait_for("the demo to load", |s| s.contains("end of log"));
    assert!(screen.contains("motor_failure_crash_01"), "{screen}");
    s.keys(&["q"]);
    let screen = s.wait_exit();
    assert!(screen.contains("radd-exit=0"), "{screen}");
}

/// Rows counted in the header ("│ N rows").
fn header_rows(screen: &str) -> Option<u64> {
    let line = screen.lines().next()?;
    let i = line.find(" rows")?;
    line[..i].rsplit(' ').next()?.parse().ok()
}

#[test]
#[ignore = "needs tmux"]
fn tail_follows_a_log_while_it_is_written() {
    if !have_tmux() {
        return;
    }
    let fixture = common::fixtures().join("sitl/normal_01.tlog");
    let data = std::fs::read(&fixture).expect("fixture");
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("growing.tlog");
    // Start with the first tenth of the flight; a tlog record boundary is not needed, the
    // reader resynchronises on frames.
    let chunk = data.len() / 10;
    std::fs::write(&path, &data[..chunk]).expect("write");
    let s = Session::start("tail", &shell(&format!("tail {}", path.display())));
    let first = s.wait_for("first rows", |s| header_rows(s).is_some_and(|n| n > 0));
    let n0 = header_rows(&first).unwrap_or(0);
    assert!(first.contains("radd tail"), "{first}");
    {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .expect("append");
        for part in data[chunk..].chunks(chunk) {
            f.write_all(part).expect("append");
            f.flush().expect("flush");
            std::thread::sleep(Duration::from_millis(300));
        }
    }
    let later = s.wait_for("more rows", |s| header_rows(s).is_some_and(|n| n > n0 + 50));
    assert!(
        later.contains("following"),
        "the live view follows the newest row:\n{later}"
    );
    s.keys(&["q"]);
    let screen = s.wait_exit();
    assert!(screen.contains("radd-exit=0"), "{screen}");
}

/// Whether this build's `source::live` opens TCP links at all.
fn live_tcp_supported() -> Result<(), String> {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").map_err(|e| e.to_string())?;
    let addr = format!("tcp:{}", listener.local_addr().map_err(|e| e.to_string())?);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let r = radd_core::source::open(&addr, &radd_core::source::OpenOptions::default())
            .map(|_| ())
            .map_err(|e| e.to_string());
        let _ = tx.send(r);
    });
    match rx.recv_timeout(Duration::from_secs(5)) {
        Ok(r) => r,
        // Still connecting after 5 s to a listening socket: it tried, so it is supported.
        Err(_) => Ok(()),
    }
}

const PYMAVLINK_SERVER: &str = r#"
import socket, sys, time
from pymavlink import mavutil
path, port_file, speed = sys.argv[1], sys.argv[2], float(sys.argv[3])
srv = socket.socket(); srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
srv.bind(("127.0.0.1", 0)); srv.listen(1)
open(port_file, "w").write(str(srv.getsockname()[1]))
conn, _ = srv.accept()
log = mavutil.mavlink_connection(path)
t0 = w0 = None
while True:
    m = log.recv_match()
    if m is None:
        break
    if t0 is None:
        t0, w0 = m._timestamp, time.time()
    wait = (m._timestamp - t0) / speed - (time.time() - w0)
    if wait > 0:
        time.sleep(wait)
    try:
        conn.sendall(m.get_msgbuf())
    except OSError:
        # The viewer quit before the flight ended.
        sys.exit(0)
time.sleep(1)
conn.close()
"#;

/// pymavlink serving a fixture flight on a TCP port of its choosing, `speed` times as fast
/// as it was flown; the directory holding the port file goes with it.
fn pymavlink_server(fixture: &str, speed: u32) -> (std::process::Child, u16, tempfile::TempDir) {
    let dir = tempfile::tempdir().expect("tempdir");
    let port_file = dir.path().join("port");
    let server = Command::new("python3")
        .args(["-c", PYMAVLINK_SERVER])
        .arg(common::fixtures().join(fixture))
        .arg(&port_file)
        .arg(speed.to_string())
        .spawn()
        .expect("python3");
    let t0 = Instant::now();
    let port = loop {
        if let Ok(p) = std::fs::read_to_string(&port_file) {
            if let Ok(p) = p.trim().parse::<u16>() {
                break p;
            }
        }
        assert!(t0.elapsed() < Duration::from_secs(10), "server port");
        std::thread::sleep(Duration::from_millis(50));
    };
    (server, port, dir)
}

#[test]
#[ignore = "needs tmux and pymavlink"]
fn tail_rings_the_bell_when_an_alert_is_raised_live_unless_told_not_to() {
    if !have_tmux() || !common::pymavlink_available() {
        return;
    }
    for (tag, flag, rings) in [("bell", "", "1"), ("nobell", " --no-bell", "0")] {
        let (mut server, port, _dir) = pymavlink_server("sitl/motor_failure_crash_01.tlog", 15);
        let s = Session::start_sized(
            tag,
            &shell(&format!("tail tcp:127.0.0.1:{port}{flag}")),
            80,
            24,
        );
        // The motor fails 78 s into the flight: about 5 s at 15x speed.
        let screen = s.wait_for("the crash's alert", |screen| screen.contains("ALERT"));
        assert_eq!(
            s.display("#{window_bell_flag}"),
            rings,
            "bell flag{flag}:\n{screen}"
        );
        s.keys(&["q"]);
        assert!(s.wait_exit().contains("radd-exit=0"));
        let _ = server.kill();
        let _ = server.wait();
    }
}

#[test]
#[ignore = "needs tmux and pymavlink"]
fn tail_a_pymavlink_server_while_the_flight_plays() {
    if !have_tmux() {
        return;
    }
    if let Err(why) = live_tcp_supported() {
        panic!("radd cannot open a tcp: link: {why}");
    }
    if !common::pymavlink_available() {
        return;
    }
    let (mut server, port, _dir) = pymavlink_server("sitl/normal_01.tlog", 15);
    let s = Session::start("tailtcp", &shell(&format!("tail tcp:127.0.0.1:{port}")));
    let first = s.wait_for("rows from the link", |s| {
        header_rows(s).is_some_and(|n| n >= 5)
    });
    assert!(
        first.contains("connected"),
        "link state in the header:\n{first}"
    );
    let n0 = header_rows(&first).unwrap_or(0);
    let later = s.wait_for("more rows while the flight plays", |s| {
        header_rows(s).is_some_and(|n| n >= n0 + 20)
    });
    assert!(selected_line(&later).contains(':'), "{later}");
    s.keys(&["q"]);
    let screen = s.wait_exit();
    assert!(screen.contains("radd-exit=0"), "{screen}");
    let _ = server.kill();
    let _ = server.wait();
}

#[test]
#[ignore = "needs tmux"]
fn a_panic_restores_the_terminal_and_shows_its_message() {
    if !have_tmux() {
        return;
    }
    let fixture = common::fixtures().join("sitl/normal_01.tlog");
    let s = Session::start(
        "panic",
        &format!(
            "env RUST_BACKTRACE=0 RADD_TUI_PANIC_AFTER_FIRST_FRAME=1 {}",
            shell(&format!("view {}", fixture.display()))
        ),
    );
    let screen = s.wait_exit();
    assert!(
        screen.contains("panicking after the first frame"),
        "{screen}"
    );
    assert!(
        screen.contains("tty-icanon"),
        "canonical mode is back:\n{screen}"
    );
    assert_eq!(s.display("#{alternate_on}"), "0", "alternate screen left");
}

#[test]
#[ignore = "needs tmux"]
fn no_color_draws_without_colour_sequences() {
    if !have_tmux() {
        return;
    }
    let fixture = common::fixtures().join("sitl/motor_failure_crash_01.tlog");
    let s = Session::start(
        "nocolor",
        &format!(
            "env NO_COLOR=1 {}",
            shell(&format!("view {}", fixture.display()))
        ),
    );
    s.wait_for("the log to load", |s| s.contains("end of log"));
    let out = Command::new("tmux")
        .args(["capture-pane", "-p", "-e", "-t", &s.name])
        .output()
        .expect("capture-pane");
    let styled = String::from_utf8_lossy(&out.stdout);
    // SGR colour parameters: 30-37/90-97 fg, 40-47/100-107 bg, 38;…/48;… extended.
    let colour = styled.split("\x1b[").skip(1).any(|seq| {
        let params = seq.split('m').next().unwrap_or("");
        params.split(';').any(|p| {
            matches!(
                p.parse::<u32>(),
                Ok(30..=38 | 40..=48 | 90..=97 | 100..=107)
            )
        })
    });
    assert!(!colour, "colour sequences with NO_COLOR set:\n{styled:?}");
    assert!(
        ["· normal", "R rule", "E ensemble", "! both", "? unjudged"]
            .iter()
            .any(|l| styled.contains(l)),
        "outcome symbols remain"
    );
    s.keys(&["q"]);
    assert!(s.wait_exit().contains("radd-exit=0"));
}

#[test]
#[ignore = "needs tmux"]
fn sigint_from_outside_restores_the_terminal() {
    if !have_tmux() {
        return;
    }
    let fixture = common::fixtures().join("sitl/normal_01.tlog");
    let s = Session::start("sigint", &shell(&format!("view {}", fixture.display())));
    s.wait_for("the log to load", |s| s.contains("end of log"));
    // The pane runs sh, whose child is radd.
    let sh = s.display("#{pane_pid}");
    let out = Command::new("pgrep")
        .args(["-P", &sh])
        .output()
        .expect("pgrep");
    let pid = String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .next()
        .expect("radd's pid")
        .to_string();
    let st = Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .expect("kill");
    assert!(st.success());
    let screen = s.wait_exit();
    assert!(screen.contains("radd-exit=0"), "{screen}");
    assert!(screen.contains("tty-icanon"), "{screen}");
    assert_eq!(s.display("#{alternate_on}"), "0");
}

#[test]
fn the_viewer_refuses_a_stdout_that_is_not_a_terminal() {
    let fixture = common::fixtures().join("sitl/normal_01.tlog");
    let out = crate::radd()
        .arg("view")
        .arg(&fixture)
        .output()
        .expect("radd runs");
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stdout.is_empty(), "nothing on stdout");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("not one") && err.contains("radd rows"),
        "{err}"
    );
}

/// The crash flight judged as `radd view --model BUILTIN` judges it.
fn judged_crash() -> Vec<radd_core::judge::matrix::Judged> {
    let cfg = radd_core::judge::engine::EngineConfig {
        rules: Vec::new(),
        model: Some(common::builtin_model()),
        profile: None,
        window: radd_core::judge::window::default_window(),
    };
    let rate = radd_core::judge::ensemble::Model::builtin().default_rows_per_second();
    radd_core::judge::engine::judge_file(
        &common::fixtures().join("sitl/motor_failure_crash_01.tlog"),
        &cfg,
        rate,
        |_| {},
    )
    .expect("judged")
}

fn view_crash_command() -> String {
    shell(&format!(
        "view {} --model {}",
        common::fixtures()
            .join("sitl/motor_failure_crash_01.tlog")
            .display(),
        common::builtin_model().display()
    ))
}

#[test]
#[ignore = "needs tmux"]
fn enter_describes_a_crash_row_with_every_broken_rule_at_80x24_and_60x15() {
    if !have_tmux() {
        return;
    }
    let rows = judged_crash();
    // The row of the crash that breaks the most rules.
    let crash = rows
        .iter()
        .max_by_key(|j| {
            (
                j.decision.violations.len(),
                std::cmp::Reverse((j.row.t * 10.0) as i64),
            )
        })
        .expect("rows");
    let rules: Vec<&str> = crash
        .decision
        .violations
        .iter()
        .map(|v| v.rule.as_str())
        .collect();
    assert!(
        rules.len() >= 3,
        "a crash row breaks several rules: {rules:?}"
    );
    let t = fmt_t(crash.row.t);
    for (w, h) in [(80u16, 24u16), (60, 15)] {
        let s = Session::start_sized(&format!("describe{w}"), &view_crash_command(), w, h);
        s.wait_for("the log to load", |s| s.contains("end of log"));
        s.go_to(&t);
        s.keys(&["Enter"]);
        let first = s.wait_for("the describe view", |scr| {
            scr.contains(&format!("row {t}")) && scr.contains("broken rules (")
        });
        // Read it whole, a page at a time: every broken rule with its sentence's
        // numbers, the votes, the alert, the messages.
        let mut seen = first.clone();
        let mut last = first;
        for _ in 0..20 {
            s.keys(&["PageDown"]);
            let now = s.capture();
            seen.push_str(&now);
            if now == last {
                break;
            }
            last = now;
        }
        for r in &rules {
            assert!(
                seen.contains(r),
                "{w}x{h}: broken rule {r} in the describe view:\n{seen}"
            );
        }
        for v in &crash.decision.violations {
            let bound = format!("bound {}", radd_core::judge::summary::Evidence::of(v).bound);
            assert!(
                seen.contains(&bound),
                "{w}x{h}: {bound} of {}:\n{seen}",
                v.rule
            );
        }
        for part in [
            "model votes: ",
            "alert 1 of",
            "reasons",
            "autopilot messages from",
        ] {
            assert!(seen.contains(part), "{w}x{h}: {part}:\n{seen}");
        }
        assert!(
            !seen.chars().any(|c| c.is_control() && c != '\n'),
            "no control character drawn"
        );
        // q closes the view, not radd.
        s.keys(&["q"]);
        let back = s.wait_for("q to close the describe view", |scr| {
            !scr.contains("broken rules (") || scr.contains("radd view")
        });
        assert!(
            back.contains("radd view"),
            "{w}x{h}: radd is still running:\n{back}"
        );
        assert!(!back.contains("radd-exit="), "{back}");
        s.keys(&["q"]);
        assert!(s.wait_exit().contains("radd-exit=0"));
    }
}

#[test]
#[ignore = "needs tmux"]
fn filters_show_only_their_rows_in_the_header_and_x_clears_them() {
    if !have_tmux() {
        return;
    }
    for (w, h) in [(80u16, 24u16), (60, 15)] {
        let s = Session::start_sized(&format!("filter{w}"), &view_crash_command(), w, h);
        s.wait_for("the log to load", |s| s.contains("end of log"));
        let table = |scr: &str| -> Vec<String> {
            scr.lines()
                .filter(|l| l.chars().nth(4).is_some_and(|c| c.is_ascii_digit()) && l.contains(':'))
                .map(str::to_string)
                .collect()
        };
        // Only anomalous rows.
        s.keys(&["o"]);
        let scr = s.wait_for("the anomalous filter", |scr| {
            scr.contains("FILTER anomalous")
        });
        let shown = table(&scr);
        assert!(!shown.is_empty(), "{scr}");
        assert!(
            shown.iter().all(|l| ["R rule", "! both", "E ensem"]
                .iter()
                .any(|m| l.contains(m))),
            "{w}x{h}: only anomalous rows:\n{scr}"
        );
        // One phase: the selected row's.
        s.keys(&["x", "g", "p"]);
        let scr = s.wait_for("the phase filter", |scr| scr.contains("FILTER phase"));
        let phase = radd_tui::format::phase_short(radd_core::telemetry::Phase::Initialisation);
        assert!(
            table(&scr).iter().all(|l| l.contains(phase)),
            "{w}x{h}:\n{scr}"
        );
        // One rule, one model, typed at the `:` prompt.
        for (cmd, header, mark) in [
            (":rule roll-tracking", "FILTER rule roll-tracking", "rule"),
            (":model lof", "FILTER model lof", "nsemble"),
        ] {
            for c in cmd.chars() {
                s.keys(&[&c.to_string()]);
            }
            s.keys(&["Enter"]);
            let scr = s.wait_for(header, |scr| {
                scr.contains(header) || scr.contains("no row matches")
            });
            assert!(scr.contains(header), "{w}x{h}: {cmd}:\n{scr}");
            let shown = table(&scr);
            assert!(!shown.is_empty(), "{scr}");
            assert!(
                shown
                    .iter()
                    .all(|l| l.contains(mark) || l.contains("! both")),
                "{w}x{h}: {cmd}:\n{scr}"
            );
        }
        s.keys(&["x"]);
        let scr = s.wait_for("x to clear the filter", |scr| !scr.contains("FILTER"));
        assert!(scr.contains("filter cleared"), "{scr}");
        s.keys(&["g"]);
        s.wait_for("every row again, normal ones too", |scr| {
            table(scr).iter().any(|l| l.contains("· normal"))
        });
        s.keys(&["q"]);
        assert!(s.wait_exit().contains("radd-exit=0"));
    }
}

#[test]
#[ignore = "needs tmux"]
fn the_problems_view_lists_damaged_input_and_the_header_keeps_its_count() {
    if !have_tmux() {
        return;
    }
    let fixture = common::fixtures().join("sitl/normal_01.tlog");
    let mut data = std::fs::read(&fixture).expect("fixture");
    // Three stretches of junk in the middle of the log: skipped bytes, read around.
    for k in 1..=3 {
        let at = data.len() * k / 4;
        for b in &mut data[at..at + 300] {
            *b = 0xA5;
        }
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("damaged.tlog");
    std::fs::write(&path, &data).expect("write");
    for (w, h) in [(80u16, 24u16), (60, 15)] {
        let s = Session::start_sized(
            &format!("problems{w}"),
            &shell(&format!("view {}", path.display())),
            w,
            h,
        );
        let scr = s.wait_for("the log to load", |s| s.contains("end of log"));
        let first = scr.lines().next().unwrap_or_default().to_string();
        assert!(
            first.contains(" problems (P)") || first.contains(" problem (P)"),
            "the count is not cut off at {w} columns: {first}"
        );
        s.keys(&["P"]);
        let scr = s.wait_for("the problems view", |scr| {
            scr.contains(" problems ") && scr.contains("input")
        });
        assert!(scr.contains("skipped"), "{scr}");
        s.keys(&["q"]);
        let scr = s.wait_for("q to close it", |scr| !scr.contains("input   "));
        assert!(!scr.contains("radd-exit="), "{scr}");
        s.keys(&["q"]);
        assert!(s.wait_exit().contains("radd-exit=0"));
    }
}

#[test]
#[ignore = "needs tmux"]
fn after_freezing_g_goes_to_the_newest_row_and_follows() {
    if !have_tmux() {
        return;
    }
    let fixture = common::fixtures().join("sitl/normal_01.tlog");
    let data = std::fs::read(&fixture).expect("fixture");
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("growing.tlog");
    for (w, h) in [(80u16, 24u16), (60, 15)] {
        let half = data.len() / 2;
        std::fs::write(&path, &data[..half]).expect("write");
        let s = Session::start_sized(
            &format!("freeze{w}"),
            &shell(&format!("tail {}", path.display())),
            w,
            h,
        );
        s.wait_for("first rows", |s| {
            header_rows(s).is_some_and(|n| n > 0) && s.contains("following")
        });
        s.keys(&["f"]);
        let frozen = s.wait_for("the freeze", |s| s.contains("FROZEN"));
        let held = selected_line(&frozen).to_string();
        {
            use std::io::Write;
            let mut f = std::fs::OpenOptions::new()
                .append(true)
                .open(&path)
                .expect("append");
            f.write_all(&data[half..]).expect("append");
        }
        let scr = s.wait_for("rows behind the freeze", |s| {
            s.contains("FROZEN +") && !s.contains("FROZEN +0 ")
        });
        assert_eq!(selected_line(&scr), held, "the frozen view holds");
        // A followed log's last row waits for more data, so the newest row is the one
        // before it.
        let rows = common::rows_at(&fixture, radd_core::telemetry::DEFAULT_RATE_HZ);
        let n = rows.len() - 1;
        let newest = fmt_t(rows[n - 1].t);
        s.wait_for("every row read", |s| {
            header_rows(s).is_some_and(|r| r >= n as u64)
        });
        s.keys(&["G"]);
        let scr = s.wait_for(&format!("G to go to the newest row, {newest}"), |s| {
            s.lines()
                .find(|l| l.starts_with('▶'))
                .is_some_and(|l| l.contains(&newest))
        });
        assert!(
            scr.contains("following") && !scr.contains("FROZEN"),
            "{scr}"
        );
        s.keys(&["q"]);
        assert!(s.wait_exit().contains("radd-exit=0"));
    }
}

#[test]
#[ignore = "needs tmux"]
fn killing_the_pane_ends_tail() {
    if !have_tmux() {
        return;
    }
    let fixture = common::fixtures().join("sitl/normal_01.tlog");
    let s = Session::start_sized(
        "hangup",
        &format!("{} tail {}", env!("CARGO_BIN_EXE_radd"), fixture.display()),
        80,
        24,
    );
    s.wait_for("rows", |screen| header_rows(screen).is_some_and(|n| n > 0));
    let pid = s.display("#{pane_pid}");
    drop(s);
    // SIGHUP and a hung-up terminal at once, as when an SSH session drops.
    let t0 = Instant::now();
    while std::path::Path::new(&format!("/proc/{pid}")).exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "radd tail (pid {pid}) still runs 10 s after its pane was killed"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
#[ignore = "needs tmux and pymavlink"]
fn tail_comes_back_after_a_20_s_outage_with_both_sides_intact_and_no_false_anomaly() {
    if !have_tmux() || !common::pymavlink_available() {
        return;
    }
    for (w, h) in [(80u16, 24u16), (60, 15)] {
        let dir = tempfile::tempdir().expect("tempdir");
        let flight = common::fixtures().join("sitl/normal_01.tlog");
        let port = common::free_port().to_string();
        // The link drops half-way through the row of 60 s …
        let mut first =
            crate::reconnect::serve(&flight, &port, "30", "60.5", "0", &dir.path().join("a.err"));
        let s = Session::start_sized(
            &format!("outage{w}"),
            &shell(&format!("tail tcp:127.0.0.1:{port}")),
            w,
            h,
        );
        assert!(first.wait(Duration::from_secs(30)).success());
        let down = s.wait_for("the link to be seen down", |scr| {
            scr.contains("reconnecting")
        });
        let before = header_rows(&down).unwrap_or(0);
        assert!(before >= 25, "rows 30–60 s of the flight:\n{down}");
        // … and comes back 20 s later, the vehicle 20 s further on.
        std::thread::sleep(Duration::from_secs(20));
        let still = s.capture();
        assert!(still.contains("reconnecting"), "{still}");
        let mut second = crate::reconnect::serve(
            &flight,
            &port,
            "80.5",
            "110",
            "0",
            &dir.path().join("b.err"),
        );
        let back = s.wait_for("rows after the outage", |scr| {
            header_rows(scr).is_some_and(|n| n >= before + 20)
        });
        assert!(!back.contains("reconnecting"), "{back}");
        assert!(second.wait(Duration::from_secs(40)).success());
        // Both sides of the seam are there: the last whole row before the drop, the first
        // after the return.
        for t in ["0:59.0", "1:22.0"] {
            let scr = s.go_to(t);
            assert!(!selected_line(&scr).contains('!'), "{scr}");
        }
        // Only anomalous rows: there are none, the seam's included (the outage itself is a
        // silence alert, not an anomalous row), as in the file of this normal flight.
        s.keys(&["o"]);
        let only = s.wait_for("the filter", |scr| scr.contains("FILTER anomalous"));
        assert!(only.contains("FILTER anomalous: 0 of"), "{only}");
        s.keys(&["q"]);
        assert!(s.wait_exit().contains("radd-exit=0"));
    }
}

#[test]
#[ignore = "needs tmux"]
fn the_plot_pane_opens_cycles_zooms_and_plots_a_field_by_name_at_80x24() {
    if !have_tmux() {
        return;
    }
    let fixture = common::fixtures().join("sitl/motor_failure_crash_01.tlog");
    let s = Session::start_sized(
        "plot",
        &shell(&format!("view {}", fixture.display())),
        80,
        24,
    );
    s.wait_for("the log to load", |s| s.contains("end of log"));
    s.keys(&["g", "e", "s"]);
    let screen = s.wait_for("s to show the verdict's first plot", |scr| {
        scr.contains("verdict 1/")
    });
    assert!(screen.contains('┃'), "a cursor at the row:\n{screen}");
    s.keys(&["c"]);
    s.wait_for("c to show the next plot", |scr| scr.contains("verdict 2/"));
    s.keys(&["C", "C"]);
    let last = s.wait_for("C to go back round to the last plot", |scr| {
        scr.lines().any(|l| {
            l.contains("verdict ") && !l.contains("verdict 1/") && !l.contains("verdict 2/")
        })
    });
    assert!(!last.contains("verdict 1/"), "{last}");
    s.keys(&["z"]);
    s.wait_for("z to zoom in to ±30 s", |scr| scr.contains("±30 s"));
    s.keys(&["Z", "Z"]);
    s.wait_for("Z twice to zoom out to ±120 s", |scr| {
        scr.contains("±120 s")
    });
    s.keys(&[":", "plot servo3", "Enter"]);
    let picked = s.wait_for(":plot servo3 to plot that field", |scr| {
        scr.contains("picked 1/1: servo3 (us)")
    });
    assert!(picked.contains("━ servo3"), "its legend:\n{picked}");
    s.keys(&[":", "plot no_such_field", "Enter"]);
    s.wait_for("an unknown name said so", |scr| {
        scr.contains("no field or group")
    });
    s.keys(&["s"]);
    s.wait_for("s to hide the plot", |scr| !scr.contains("servo3 (us)"));
    s.keys(&["q"]);
    let screen = s.wait_exit();
    assert!(screen.contains("radd-exit=0"), "{screen}");
}

/// The two times at the ends of the plot's legend line.
fn plot_ends(screen: &str) -> Option<String> {
    screen
        .lines()
        .find(|l| l.contains(" … ") && l.contains('━'))
        .map(|l| {
            l.trim()
                .rsplit("  ")
                .next()
                .unwrap_or_default()
                .trim()
                .to_string()
        })
}

#[test]
#[ignore = "needs tmux"]
fn in_tail_the_plot_moves_with_the_newest_row() {
    if !have_tmux() {
        return;
    }
    let fixture = common::fixtures().join("sitl/normal_01.tlog");
    let data = std::fs::read(&fixture).expect("fixture");
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("growing.tlog");
    let chunk = data.len() / 4;
    std::fs::write(&path, &data[..chunk]).expect("write");
    let s = Session::start("tailplot", &shell(&format!("tail {}", path.display())));
    s.wait_for("first rows", |s| header_rows(s).is_some_and(|n| n > 10));
    s.keys(&["s"]);
    let first = s.wait_for("the plot", |scr| plot_ends(scr).is_some());
    let ends0 = plot_ends(&first).unwrap_or_default();
    {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .expect("append");
        f.write_all(&data[chunk..2 * chunk]).expect("append");
        f.flush().expect("flush");
    }
    let later = s.wait_for("the plot to move on", |scr| {
        plot_ends(scr).is_some_and(|e| e != ends0)
    });
    assert!(later.contains("following"), "{later}");
    s.keys(&["q"]);
    let screen = s.wait_exit();
    assert!(screen.contains("radd-exit=0"), "{screen}");
}

//! `radd watch`: the headless daemon. The engine runs on a live link and every alert
//! raised or cleared goes to the operator where they already look: a STATUSTEXT back over
//! the link (ground stations show it), a command run with the alert as JSON on stdin, and
//! a JSON-lines file. None of them may hold up detection: the STATUSTEXT is one short
//! write, the command runs on its own thread behind a bounded queue, the file is a line.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use mavlink::dialects::ardupilotmega::{MavMessage, MavSeverity, STATUSTEXT_DATA};
use mavlink::{MAVLinkV2MessageRaw, MavHeader};
use serde::Deserialize;
use serde_json::{Map, Value, json};

use crate::decide::Alert;
use crate::ingest::live::LinkHandle;

/// STATUSTEXT's text field, in bytes.
pub const STATUSTEXT_LEN: usize = 50;
/// A longer text is cut to this many chunks: an alert is a headline, not a report, and a
/// telemetry radio is slow.
pub const MAX_CHUNKS: usize = 4;
/// radd's STATUSTEXT ids by default: the vehicle's system (1, ArduPilot's default
/// SYSID_THISMAV) and MAV_COMP_ID_ONBOARD_COMPUTER. radd runs on the companion computer,
/// a component of the vehicle; ground stations file a STATUSTEXT under the system it came
/// from, so one from a GCS id (255) risks being shown nowhere.
pub const DEFAULT_SYSID: u8 = 1;
pub const DEFAULT_COMPID: u8 = 191;
pub const DEFAULT_HOOK_TIMEOUT: Duration = Duration::from_secs(10);
/// Alerts waiting for the hook; more are dropped (and counted) rather than queued for ever.
pub const HOOK_QUEUE: usize = 8;

/// `watch.toml`: everything `radd watch` takes as a flag, except the address. Flags win.
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WatchConfig {
    /// `["statustext"]` or empty.
    pub notify: Option<Vec<Notify>>,
    pub sysid: Option<u8>,
    pub compid: Option<u8>,
    pub on_alert: Option<String>,
    /// Seconds.
    pub on_alert_timeout: Option<f64>,
    pub alerts_log: Option<PathBuf>,
    pub rules: Option<Vec<PathBuf>>,
    pub model: Option<PathBuf>,
    pub window: Option<usize>,
    pub threshold: Option<f64>,
    pub hysteresis: Option<f64>,
    pub rate: Option<f64>,
    pub no_request: Option<bool>,
    /// Seconds, or `"forever"`.
    pub reconnect_for: Option<ReconnectFor>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Notify {
    Statustext,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum ReconnectFor {
    Seconds(f64),
    Word(String),
}

impl ReconnectFor {
    /// As `--reconnect-for` spells it.
    pub fn as_arg(&self) -> String {
        match self {
            ReconnectFor::Seconds(s) => s.to_string(),
            ReconnectFor::Word(w) => w.clone(),
        }
    }
}

impl WatchConfig {
    pub fn load(path: &Path) -> anyhow::Result<WatchConfig> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        // Relative paths in the file are relative to the file, as a unit's config is read
        // from wherever the service happens to start.
        let base = path.parent().unwrap_or(Path::new("."));
        let mut cfg = Self::parse(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        let rebase = |p: &mut PathBuf| {
            if p.is_relative() {
                *p = base.join(&*p);
            }
        };
        cfg.alerts_log.as_mut().map(rebase);
        cfg.model.as_mut().map(rebase);
        if let Some(r) = cfg.rules.as_mut() {
            r.iter_mut().for_each(rebase);
        }
        Ok(cfg)
    }

    /// Parses the TOML; errors name the line and column (toml's message does).
    pub fn parse(text: &str) -> Result<WatchConfig, String> {
        toml::from_str(text).map_err(|e| e.to_string())
    }
}

/// One alert as the notifiers see it.
pub struct AlertEvent<'a> {
    pub alert: &'a Alert,
    /// `raised`, `cleared`, or `open` (still open when the stream ended).
    pub state: &'a str,
    /// Receiver clock of the row that raised or cleared it (s since the Unix epoch).
    pub recv_t: f64,
    /// When radd decided (s since the Unix epoch).
    pub wall_t: f64,
}

impl AlertEvent<'_> {
    /// `output::alert_json` plus the two clocks.
    pub fn json(&self) -> Map<String, Value> {
        let mut obj = crate::output::alert_json(self.alert, self.state);
        let num = |v: f64| serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number);
        obj.insert("recv_t".into(), num(self.recv_t));
        obj.insert("wall_t".into(), num(self.wall_t));
        obj.insert(
            "text".into(),
            json!(statustext_text(self.alert, self.state)),
        );
        obj
    }
}

pub fn wall_now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// The reason an alert is named by: most rows flagged; on a tie a rule before a model
/// (a rule names the field that went wrong), then by name, so the choice is stable.
pub fn top_reason(reasons: &BTreeMap<String, usize>) -> Option<&str> {
    let is_model = |r: &str| crate::ensemble::model::MODELS.contains(&r);
    reasons
        .iter()
        .min_by(|(a, na), (b, nb)| {
            nb.cmp(na)
                .then(is_model(a).cmp(&is_model(b)))
                .then(a.cmp(b))
        })
        .map(|(r, _)| r.as_str())
}

/// The text a ground station shows, e.g. `radd: ALERT on-mission.throttle +3 ON MISSION`
/// and `radd: clear on-mission.throttle ON MISSION 26s`. Printable ASCII only: rule ids
/// come from rules files anyone may write, and ground stations differ on UTF-8.
pub fn statustext_text(alert: &Alert, state: &str) -> String {
    let top = top_reason(&alert.reasons).unwrap_or("anomaly");
    let others = alert.reasons.len().saturating_sub(1);
    let more = if others > 0 && state == "raised" {
        format!(" +{others}")
    } else {
        String::new()
    };
    let phase = alert.phases.first().map_or("", |p| p.name());
    let text = match (state, alert.end) {
        ("raised", _) => format!("radd: ALERT {top}{more} {phase}"),
        (_, Some(end)) => format!("radd: clear {top} {phase} {:.0}s", end - alert.start),
        _ => format!("radd: open {top} {phase}"),
    };
    ascii(&crate::text::sanitize(&text))
}

fn ascii(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_graphic() || c == ' ' {
                c
            } else {
                '?'
            }
        })
        .collect()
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

/// Sends alerts as STATUSTEXT over the link, with ids of its own (not the link's GCS
/// heartbeat ids), so its sequence numbers are its own as MAVLink wants per component.
/// Always MAVLink 2: the chunk fields are extensions MAVLink 1 cannot carry.
pub struct StatusText {
    link: LinkHandle,
    sysid: u8,
    compid: u8,
    seq: u8,
    next_id: u16,
}

impl StatusText {
    pub fn new(link: LinkHandle, sysid: u8, compid: u8) -> StatusText {
        StatusText {
            link,
            sysid,
            compid,
            seq: 0,
            next_id: 1,
        }
    }

    /// The frames of one alert (also what the tests parse).
    pub fn frames(&mut self, ev: &AlertEvent) -> Vec<Vec<u8>> {
        let severity = match ev.state {
            "raised" => MavSeverity::MAV_SEVERITY_WARNING,
            _ => MavSeverity::MAV_SEVERITY_INFO,
        };
        let text = statustext_text(ev.alert, ev.state);
        let chunks = statustext_chunks(&text, severity, self.next_id);
        if chunks.len() > 1 {
            self.next_id = self.next_id.checked_add(1).unwrap_or(1);
        }
        chunks
            .into_iter()
            .map(|c| {
                let header = MavHeader {
                    system_id: self.sysid.into(),
                    component_id: self.compid,
                    sequence: self.seq,
                };
                self.seq = self.seq.wrapping_add(1);
                let mut raw = MAVLinkV2MessageRaw::new();
                raw.serialize_message(header, &MavMessage::STATUSTEXT(c));
                raw.raw_bytes().to_vec()
            })
            .collect()
    }

    pub fn notify(&mut self, ev: &AlertEvent) -> Result<(), String> {
        for f in self.frames(ev) {
            self.link
                .send_raw(&f)
                .map_err(|e| format!("STATUSTEXT not sent: {e}"))?;
        }
        Ok(())
    }
}

/// Appends each alert as a JSON line, flushed at once (a crash loses nothing written).
pub struct AlertsLog {
    file: File,
    path: PathBuf,
}

impl AlertsLog {
    pub fn open(path: &Path) -> anyhow::Result<AlertsLog> {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| anyhow::anyhow!("--alerts-log {}: {e}", path.display()))?;
        Ok(AlertsLog {
            file,
            path: path.to_path_buf(),
        })
    }

    pub fn notify(&mut self, ev: &AlertEvent) -> Result<(), String> {
        let mut line = serde_json::to_vec(&ev.json()).map_err(|e| e.to_string())?;
        line.push(b'\n');
        // One write per line: with O_APPEND a line is never interleaved with another writer's.
        self.file
            .write_all(&line)
            .and_then(|()| self.file.flush())
            .map_err(|e| format!("{}: {e}", self.path.display()))
    }
}

/// How one hook run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum HookOutcome {
    Exited(i32),
    Signalled,
    TimedOut,
    Failed(String),
}

/// Runs `sh -c CMD` per alert on a worker thread, the alert JSON on its stdin. A run is
/// killed (its whole process group) at the timeout. The queue is bounded: when hooks pile
/// up, new alerts are dropped and counted rather than waited for.
pub struct CommandHook {
    tx: Option<SyncSender<String>>,
    worker: Option<JoinHandle<()>>,
    dropped: u64,
}

impl CommandHook {
    /// `report` gets a line for every run that did not exit 0.
    pub fn start(
        command: String,
        timeout: Duration,
        report: impl Fn(String) + Send + 'static,
    ) -> anyhow::Result<CommandHook> {
        let (tx, rx) = mpsc::sync_channel::<String>(HOOK_QUEUE);
        let worker = std::thread::Builder::new()
            .name("radd on-alert".into())
            .spawn(move || hook_worker(&command, timeout, rx, report))?;
        Ok(CommandHook {
            tx: Some(tx),
            worker: Some(worker),
            dropped: 0,
        })
    }

    pub fn notify(&mut self, ev: &AlertEvent) -> Result<(), String> {
        let json = serde_json::to_string(&ev.json()).map_err(|e| e.to_string())?;
        let Some(tx) = &self.tx else {
            return Err("the hook has stopped".into());
        };
        match tx.try_send(json) {
            Ok(()) => Ok(()),
            Err(TrySendError::Full(_)) => {
                self.dropped += 1;
                Err(format!(
                    "--on-alert: {HOOK_QUEUE} runs already waiting; this alert is not passed on ({} dropped so far)",
                    self.dropped
                ))
            }
            Err(TrySendError::Disconnected(_)) => Err("the hook worker has stopped".into()),
        }
    }

    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

impl Drop for CommandHook {
    /// Runs what is queued (each within its timeout), then returns.
    fn drop(&mut self) {
        self.tx = None;
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

fn hook_worker(command: &str, timeout: Duration, rx: Receiver<String>, report: impl Fn(String)) {
    for json in rx {
        match run_hook(command, &json, timeout) {
            HookOutcome::Exited(0) => {}
            HookOutcome::Exited(code) => report(format!("--on-alert exited with status {code}")),
            HookOutcome::Signalled => report("--on-alert was killed by a signal".into()),
            HookOutcome::TimedOut => report(format!(
                "--on-alert still running after {:.1} s: killed",
                timeout.as_secs_f64()
            )),
            HookOutcome::Failed(e) => report(format!("--on-alert could not run: {e}")),
        }
    }
}

/// One run: spawn, feed stdin from a thread (a hook that never reads must not block us),
/// poll for the exit until the deadline, then kill the process group.
pub fn run_hook(command: &str, input: &str, timeout: Duration) -> HookOutcome {
    let mut cmd = Command::new("sh");
    cmd.arg("-c")
        .arg(command)
        .stdin(Stdio::piped())
        // The hook's output is diagnostics: to radd's stderr, never into radd's stdout.
        .stdout(stderr_stdio())
        .stderr(Stdio::inherit());
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        // Its own group: the timeout kills what the shell started too, and a Ctrl-C at
        // radd's terminal does not reach it.
        cmd.process_group(0);
    }
    let mut child = match cmd.spawn() {
        Ok(c) => c,
        Err(e) => return HookOutcome::Failed(e.to_string()),
    };
    if let Some(mut stdin) = child.stdin.take() {
        let input = input.as_bytes().to_vec();
        std::thread::spawn(move || {
            // A hook that exits without reading closes the pipe: not an error.
            let _ = stdin.write_all(&input);
            let _ = stdin.write_all(b"\n");
        });
    }
    let deadline = Instant::now() + timeout;
    loop {
        match child.try_wait() {
            Ok(Some(status)) => {
                return match status.code() {
                    Some(c) => HookOutcome::Exited(c),
                    None => HookOutcome::Signalled,
                };
            }
            Ok(None) if Instant::now() >= deadline => {
                kill_group(&mut child);
                return HookOutcome::TimedOut;
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(20)),
            Err(e) => return HookOutcome::Failed(e.to_string()),
        }
    }
}

fn kill_group(child: &mut Child) {
    #[cfg(unix)]
    {
        if let Ok(pid) = i32::try_from(child.id()) {
            // SAFETY: kill(2) with a negative pid signals the process group the child
            // leads (process_group(0) above); it touches no memory.
            unsafe {
                libc::kill(-pid, libc::SIGKILL);
            }
        }
    }
    let _ = child.kill();
    let _ = child.wait();
}

fn stderr_stdio() -> Stdio {
    #[cfg(unix)]
    {
        use std::os::fd::AsFd;
        if let Ok(fd) = std::io::stderr().as_fd().try_clone_to_owned() {
            return Stdio::from(fd);
        }
    }
    Stdio::inherit()
}

/// Every configured notifier; each failure is reported and never stops the others.
#[derive(Default)]
pub struct Notifiers {
    pub statustext: Option<StatusText>,
    pub alerts_log: Option<AlertsLog>,
    pub hook: Option<CommandHook>,
}

impl Notifiers {
    /// The link first (the operator's screen), then the file, then the hook's queue.
    pub fn notify(&mut self, ev: &AlertEvent, mut report: impl FnMut(String)) {
        if ev.state != "open" {
            if let Some(s) = self.statustext.as_mut() {
                if let Err(e) = s.notify(ev) {
                    report(e);
                }
            }
        }
        if let Some(l) = self.alerts_log.as_mut() {
            if let Err(e) = l.notify(ev) {
                report(e);
            }
        }
        if let Some(h) = self.hook.as_mut() {
            if let Err(e) = h.notify(ev) {
                report(e);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::telemetry::Phase;

    fn alert(reasons: &[(&str, usize)], end: Option<f64>) -> Alert {
        Alert {
            start: 80.0,
            end,
            onset: 78.0,
            phases: vec![Phase::OnMission, Phase::Landing],
            reasons: reasons.iter().map(|(r, n)| (r.to_string(), *n)).collect(),
            rows: 3,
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
            statustext_text(&a, "raised"),
            "radd: ALERT on-mission.throttle +1 ON MISSION"
        );
        assert_eq!(
            statustext_text(&a, "cleared"),
            "radd: clear on-mission.throttle ON MISSION 26s"
        );
        assert!(statustext_text(&a, "raised").len() <= STATUSTEXT_LEN);
    }

    #[test]
    fn hostile_rule_ids_are_made_printable_ascii() {
        let a = alert(&[("evil\x1b[2J\u{9b}é", 1)], None);
        let t = statustext_text(&a, "raised");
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

    #[test]
    fn config_rejects_unknown_keys_and_reads_known_ones() {
        let cfg = WatchConfig::parse(
            "notify = [\"statustext\"]\nsysid = 1\ncompid = 191\non_alert = \"logger\"\n\
             on_alert_timeout = 2.5\nreconnect_for = \"forever\"\nwindow = 7\n",
        )
        .unwrap();
        assert_eq!(cfg.notify, Some(vec![Notify::Statustext]));
        assert_eq!(cfg.compid, Some(191));
        assert_eq!(
            cfg.reconnect_for,
            Some(ReconnectFor::Word("forever".into()))
        );
        assert_eq!(cfg.window, Some(7));
        let e = WatchConfig::parse("notfy = []\n").unwrap_err();
        assert!(e.contains("notfy") && e.contains("line 1"), "{e}");
        let e = WatchConfig::parse("sysid = 300\n").unwrap_err();
        assert!(e.contains("sysid") || e.contains("300"), "{e}");
        let cfg = WatchConfig::parse("reconnect_for = 30\n").unwrap();
        assert_eq!(cfg.reconnect_for.unwrap().as_arg(), "30");
    }

    #[test]
    fn the_example_config_parses() {
        let cfg = WatchConfig::parse(include_str!("../examples/watch.toml")).unwrap();
        assert_eq!(cfg.notify, Some(vec![Notify::Statustext]));
        assert_eq!(
            (cfg.sysid, cfg.compid),
            (Some(DEFAULT_SYSID), Some(DEFAULT_COMPID))
        );
        assert_eq!(cfg.on_alert_timeout, Some(10.0));
        assert_eq!(
            cfg.reconnect_for,
            Some(ReconnectFor::Word("forever".into()))
        );
    }

    #[test]
    fn a_hook_gets_the_json_and_a_hanging_one_is_killed() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let cmd = format!("cat > {}", out.display());
        assert_eq!(
            run_hook(&cmd, "{\"a\":1}", Duration::from_secs(5)),
            HookOutcome::Exited(0)
        );
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "{\"a\":1}\n");
        let t = Instant::now();
        assert_eq!(
            run_hook("sleep 30", "{}", Duration::from_millis(300)),
            HookOutcome::TimedOut
        );
        assert!(t.elapsed() < Duration::from_secs(5));
        assert_eq!(
            run_hook("exit 3", "{}", Duration::from_secs(5)),
            HookOutcome::Exited(3)
        );
    }
}

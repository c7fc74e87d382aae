//! What the streaming commands share: opening the source the arguments name, reporting
//! what the stream says besides rows, the loop that judges it, and the summary line.

use std::io::Write as _;
use std::path::Path;
use std::time::Duration;

use radd_core::StopToken;
use radd_core::judge::engine::{Engine, Judge};
use radd_core::judge::matrix::Judged;
use radd_core::judge::window::Change;
use radd_core::source::live::LinkOptions;
use radd_core::source::{OpenOptions, input, live};
use radd_core::stream::{Flight, Note, ReadError, RowStream, read_flight_at};
use radd_core::telemetry::{AssemblerConfig, DEFAULT_RATE_HZ};
use radd_core::text::{count, sanitize};
use radd_core::vehicle::{Vehicle, VehicleKind};

use crate::cli::{JudgeArgs, SourceArgs};

/// How long a live link may stay down before the commands that end with their input
/// (`check`, `rows`, `score`) give up, unless `--reconnect-for` says otherwise. `tail`
/// and `watch` keep reconnecting (a vehicle reboots for longer than this).
pub const DEFAULT_GIVE_UP: Duration = Duration::from_secs(10);

/// The rows per second a stream is read at: `--rate` (`requested`), else `judge`'s
/// ([`Judge::rows_per_second`]), else radd's default.
pub fn rate_for(requested: Option<f64>, judge: Option<&Judge>) -> f64 {
    requested.unwrap_or_else(|| judge.map_or(DEFAULT_RATE_HZ, Judge::rows_per_second))
}

/// What a judging command runs: the judge the arguments name, the source read at its rate
/// ([`rate_for`]), and the window counted in the rows that source gives.
///
/// # Errors
/// The rules, model or profile cannot be read, the window is out of range, or the source
/// cannot be opened.
pub fn open_judged(
    src: &SourceArgs,
    judge: &JudgeArgs,
    stop: &StopToken,
    give_up: Option<Duration>,
) -> anyhow::Result<(Engine, RowStream)> {
    let made = judge.judge()?;
    open_judged_with(src, judge, made, stop, give_up)
}

/// [`open_judged`] with the judge already made (one judge cloned for many logs).
///
/// # Errors
/// The window is out of range, or the source cannot be opened.
pub fn open_judged_with(
    src: &SourceArgs,
    args: &JudgeArgs,
    judge: Judge,
    stop: &StopToken,
    give_up: Option<Duration>,
) -> anyhow::Result<(Engine, RowStream)> {
    let stream = open_stream(src, rate_for(src.rate, Some(&judge)), stop, give_up)?;
    let window = args
        .engine_config(stream.rows_per_second(), judge.model_rows_per_second())?
        .window;
    Ok((Engine::with_window(judge, window), stream))
}

/// Opens the source the arguments name, as a row stream of `rate_hz` rows a second.
/// `give_up`: how long a live link may be down when `--reconnect-for` is not given
/// (`None`: for ever).
///
/// # Errors
/// The file or link cannot be opened.
pub fn open_stream(
    src: &SourceArgs,
    rate_hz: f64,
    stop: &StopToken,
    give_up: Option<Duration>,
) -> anyhow::Result<RowStream> {
    let silence = Duration::try_from_secs_f64(src.silence).ok();
    let opts = OpenOptions {
        follow: src.follow,
        stop: stop.clone(),
        link: LinkOptions {
            no_request: src.no_request,
            give_up_after: src.reconnect_for.map_or(give_up, |r| r.0),
            silence: silence
                .filter(|d| !d.is_zero())
                .or(LinkOptions::default().silence),
            vehicle_sysid: src.vehicle_sysid,
            ..LinkOptions::default()
        },
    };
    Ok(RowStream::open(
        &src.source,
        &opts,
        AssemblerConfig {
            rate_hz,
            silence_s: src.silence,
            vehicle_sysid: src.vehicle_sysid,
        },
    )?)
}

/// Whether the source is live (a link, or a file followed): output is flushed per row.
pub fn is_live(src: &SourceArgs) -> bool {
    src.follow || live::is_address(&src.source)
}

/// Where what a stream says for people goes: stderr as it happens, or kept with the log
/// it is about when one run judges many logs at once.
///
/// Input damage repeats: a real log can have a thousand stretches of skipped bytes. The
/// first problem of each kind (its text with the numbers taken out) is said as it
/// happens, the rest are counted and told in one line at the end — each one in full
/// with `--verbose`.
#[derive(Debug, Default)]
pub struct Say {
    kept: Option<Vec<String>>,
    verbose: bool,
    /// The vehicle kind last named: said once per kind, however often its facts change.
    said_kind: Option<VehicleKind>,
    /// Problems by kind, in the order first seen: the first one's text, and how many more.
    repeats: Vec<(String, String, u64)>,
}

impl Say {
    /// Lines go to stderr.
    pub fn stderr(verbose: bool) -> Say {
        Say {
            verbose,
            ..Say::default()
        }
    }

    /// Lines are kept, for [`Say::into_kept`].
    pub fn keep(verbose: bool) -> Say {
        Say {
            kept: Some(Vec::new()),
            verbose,
            ..Say::default()
        }
    }

    /// One line, its control characters stripped.
    pub fn line(&mut self, text: &str) {
        let text = sanitize(text);
        match &mut self.kept {
            Some(kept) => kept.push(text),
            // Not eprintln!: a closed stderr is no reason to stop judging.
            None => {
                let _ = writeln!(std::io::stderr(), "radd: {text}");
            }
        }
    }

    /// A problem in the input: said if it is the first of its kind (or `--verbose`),
    /// else counted.
    pub fn problem(&mut self, text: &str) {
        if self.verbose {
            self.line(text);
            return;
        }
        let kind: String = text
            .split(|c: char| c.is_ascii_digit())
            .filter(|part| !part.is_empty())
            .collect::<Vec<_>>()
            .join("#");
        match self.repeats.iter_mut().find(|(k, _, _)| *k == kind) {
            Some((_, _, more)) => *more += 1,
            None => {
                self.repeats.push((kind, text.to_string(), 0));
                self.line(text);
            }
        }
    }

    /// One line per kind of problem that repeated: how many more there were.
    pub fn repeats(&mut self) {
        for (_, first, more) in std::mem::take(&mut self.repeats) {
            if more > 0 {
                self.line(&format!(
                    "{} like \"{first}\" (--verbose lists each)",
                    count(more, "more problem", "more problems")
                ));
            }
        }
    }

    pub fn into_kept(mut self) -> Vec<String> {
        self.repeats();
        self.kept.take().unwrap_or_default()
    }
}

/// Reads whole logs for the commands that learn from them (`learn`, `mine`, `train`) at
/// `rate_hz` rows a second, saying their input problems as `check` does: the first of
/// each kind as it comes, the rest counted (each one with `verbose`).
///
/// # Errors
/// A log cannot be read, or gives no rows.
pub fn read_flights<P: AsRef<Path>>(
    logs: &[P],
    rate_hz: f64,
    verbose: bool,
) -> anyhow::Result<Vec<Flight>> {
    let mut say = Say::stderr(verbose);
    let mut flights = Vec::with_capacity(logs.len());
    for log in logs {
        let log = log.as_ref();
        match read_flight_at(log, rate_hz) {
            Ok(flight) => {
                for p in &flight.problems {
                    say.problem(p);
                }
                flights.push(flight);
            }
            Err(ReadError::NoRows { problems, .. }) => {
                for p in &problems {
                    say.problem(p);
                }
                say.repeats();
                anyhow::bail!("{}: no rows", input::display_name(log));
            }
            Err(e) => {
                say.repeats();
                return Err(e.into());
            }
        }
    }
    say.repeats();
    Ok(flights)
}

/// What the stream says besides rows.
pub fn report_note(note: &Note, say: &mut Say) {
    match note {
        Note::Problem(p) => say.problem(&p.to_string()),
        Note::Connected(peer) => say.line(&format!("connected to {peer}")),
        Note::Gap(reason) => say.line(&format!("gap in the stream: {reason}")),
        Note::Silence(s, _) => say.line(&s.describe()),
        Note::Clock(text) => say.line(text),
        Note::LinkLost(reason) => say.line(&format!("link lost: {reason}")),
        Note::Vehicle(v) => {
            if let Some(line) = vehicle_line(v) {
                if say.said_kind != Some(v.kind) {
                    say.line(&line);
                    say.said_kind = Some(v.kind);
                }
            }
        }
    }
}

/// The one line that names a vehicle radd's multirotor rules and model do not fit.
pub fn vehicle_line(v: &Vehicle) -> Option<String> {
    match v.kind {
        VehicleKind::Multirotor | VehicleKind::Unknown => None,
        _ => {
            let name = v
                .firmware_family()
                .map(str::to_string)
                .or_else(|| v.mav_type_name())
                .unwrap_or_else(|| "vehicle".into());
            Some(format!(
                "{name} ({kind}): judged only by the rules that hold for a {kind} (sensor health, link, commands); the multirotor rules and the model do not apply",
                kind = v.kind
            ))
        }
    }
}

/// How the armed state was known, where it was not the autopilot saying so directly.
pub fn armed_evidence_lines(stream: &RowStream) -> Vec<String> {
    stream
        .armed_evidence()
        .iter()
        .filter(|by| !by.is_direct())
        .map(|by| format!("{}: armed state from {}", stream.describe(), by.explain()))
        .collect()
}

/// The line every streaming command ends with.
pub fn summary(stream: &RowStream, say: &mut Say) {
    say.repeats();
    for line in armed_evidence_lines(stream) {
        say.line(&line);
    }
    let s = stream.stats();
    let c = stream.clock_stats();
    let mut clocks = Vec::new();
    if c.reboots > 0 {
        clocks.push(count(c.reboots, "reboot", "reboots"));
    }
    if c.vehicle_outliers > 0 {
        clocks.push(format!(
            "{} messages dropped for a clock outlier",
            c.vehicle_outliers
        ));
    }
    if c.receiver_outliers > 0 {
        clocks.push(format!(
            "{} record times that were outliers",
            c.receiver_outliers
        ));
    }
    if c.frozen > 0 {
        clocks.push(format!("the vehicle's clock froze {} times", c.frozen));
    }
    if c.jumps > 0 {
        clocks.push(format!("{} clock jumps ahead", c.jumps));
    }
    let clocks = if clocks.is_empty() {
        String::new()
    } else {
        format!("; {}", clocks.join(", "))
    };
    say.line(&format!(
        "{}: {} rows from {} frames ({} bad CRC, {} unknown, {} undecodable, {} bytes skipped{clocks})",
        stream.describe(),
        stream.rows(),
        s.frames,
        s.bad_crc,
        s.unknown,
        s.undecodable,
        s.skipped_bytes
    ));
}

/// What a judged stream hands its face: a row with the alert change it caused, or an
/// alert change that no row caused (the vehicle fell silent, or spoke again).
#[expect(
    clippy::large_enum_variant,
    reason = "handed over once and dropped; rows are nearly every value, boxing them would allocate per row"
)]
pub enum Judgement {
    Row(Judged, Option<Change>),
    /// With the receiver time of the change (s).
    Alert(Change, f64),
}

/// Judges every row of a stream with `engine`, reporting what is not a row, until it ends
/// or `stop`: the loop `check` and `watch` share.
///
/// # Errors
/// The first error `on` returns.
pub fn judge_stream(
    stream: &mut RowStream,
    engine: &mut Engine,
    stop: &StopToken,
    say: &mut Say,
    mut on: impl FnMut(Judgement) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    // Both callbacks hand on through `on` and use the engine; the cells let each borrow
    // them in turn.
    let on = std::cell::RefCell::new(&mut on);
    let engine = std::cell::RefCell::new(engine);
    // The vehicle a note announced, for the engine before the next row.
    let vehicle = std::cell::Cell::new(None);
    let say = std::cell::RefCell::new(say);
    radd_core::stream::for_each_row(
        stream,
        stop,
        |row| {
            let mut engine = engine.borrow_mut();
            if let Some(v) = vehicle.take() {
                if let Some(line) = engine.set_vehicle(&v) {
                    say.borrow_mut().line(&line);
                }
            }
            let (judged, change) = engine.step(row);
            (on.borrow_mut())(Judgement::Row(judged, change))
        },
        |note| {
            if let Note::Silence(s, phase) = &note {
                // Reported as the alert it raises; the stderr line would say it twice.
                if let Some(change) = engine.borrow_mut().silence(s, *phase) {
                    return (on.borrow_mut())(Judgement::Alert(change, s.recv_t));
                }
                return Ok(());
            }
            report_note(&note, &mut say.borrow_mut());
            if let Note::Vehicle(v) = note {
                vehicle.set(Some(*v));
            }
            Ok(())
        },
    )
}

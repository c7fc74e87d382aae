//! `radd learn`: a vehicle profile (mined range rules and the trained ensemble, with the
//! vehicle's identity) from normal flights of one vehicle.

use std::path::Path;

use radd_core::judge::engine::{Engine, EngineConfig};
use radd_core::judge::profile::{self, LearnError};
use radd_core::judge::window::{self, Alert, Change};
use radd_core::source::input::display_name;
use radd_core::stream::read_flight_at;
use radd_core::telemetry::DEFAULT_RATE_HZ;
use radd_core::text::{count, sanitize};
use radd_tui::format::fmt_t;

use super::outcome::Outcome;
use super::stream::read_flights;
use crate::cli::LearnArgs;

/// # Errors
/// A log that cannot be read or has no rows, flights of different vehicles, training that
/// fails, or the profile cannot be written.
pub fn run(args: &LearnArgs) -> anyhow::Result<Outcome> {
    let flights = read_flights(&args.logs, args.rate, args.problems.verbose)?;
    let command: Vec<String> = std::env::args().map(|a| sanitize(&a)).collect();
    let name = args.output.display().to_string();
    let created = radd_core::files::rfc3339_utc(std::time::SystemTime::now());
    let learnt = match profile::learn(&flights, &name, &command.join(" "), created) {
        Ok(p) => p,
        Err(e @ LearnError::Identity { .. }) => anyhow::bail!("{e}"),
        Err(e) => anyhow::bail!("cannot learn a profile: {e}"),
    };
    learnt.save(&args.output)?;
    let rows: usize = flights.iter().map(|f| f.rows.len()).sum();
    let n = flights.len();
    eprintln!(
        "radd: learnt {} and the ensemble from {} of {} of {}; wrote {name}",
        count(learnt.rules.len() as u64, "rule", "rules"),
        count(rows as u64, "row", "rows"),
        count(n as u64, "flight", "flights"),
        sanitize(&learnt.vehicle.describe()),
    );
    for log in &args.logs {
        match defaults_alerts(log) {
            Ok(alerts) if !alerts.is_empty() => say_defaults_alert(log, &alerts),
            Ok(_) => {}
            Err(e) => eprintln!(
                "radd: {}: cannot judge it with the defaults: {}",
                display_name(log),
                sanitize(&format!("{e:#}"))
            ),
        }
    }
    Ok(Outcome::Fine)
}

/// The alerts the defaults raise on a log, judged as `radd check` judges it: at radd's
/// row rate (a CSV keeps its own rows), with the default window over those rows.
fn defaults_alerts(log: &Path) -> anyhow::Result<Vec<Alert>> {
    let flight = read_flight_at(log, DEFAULT_RATE_HZ)?;
    let mut engine = Engine::new(&EngineConfig {
        window: window::default_window_at(flight.rows_per_second()),
        ..EngineConfig::default()
    })?;
    engine.set_vehicle(&flight.vehicle);
    let mut alerts = Vec::new();
    for row in flight.rows {
        if let (_, Some(Change::Cleared(a))) = engine.step(row) {
            alerts.push(a);
        }
    }
    alerts.extend(engine.finish());
    Ok(alerts)
}

/// A profile adds to the defaults and cannot quiet them: what they alert on a flight
/// given as normal, they will alert on every flight like it. Said so that the user can
/// change the rule (a ceiling above the legal 120 m, a pack they know sags) or leave the
/// flight out.
fn say_defaults_alert(log: &Path, alerts: &[Alert]) {
    const SHOWN: usize = 3;
    let n = alerts.len();
    eprintln!(
        "radd: {}: the defaults raise {} on this flight, learnt from as normal; a \
         profile adds to the defaults and does not quiet them (leave the flight out, or, if \
         this is normal for the vehicle, change the rule in a copy of the defaults and judge \
         with --rules):",
        display_name(log),
        count(n as u64, "alert", "alerts"),
    );
    for a in alerts.iter().take(SHOWN) {
        eprintln!("radd:   at {}: {}", fmt_t(a.start), sanitize(&a.headline()));
    }
    if n > SHOWN {
        eprintln!("radd:   and {} more", n - SHOWN);
    }
}

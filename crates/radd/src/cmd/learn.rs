//! `radd learn`: a vehicle profile (mined range rules and the trained ensemble, with the
//! vehicle's identity) from normal flights of one vehicle.

use radd_core::judge::profile::{self, LearnError};
use radd_core::stream::{ReadError, read_flight_at};
use radd_core::text::sanitize;

use super::outcome::Outcome;
use crate::cli::LearnArgs;

/// # Errors
/// A log that cannot be read or has no rows, flights of different vehicles, training that
/// fails, or the profile cannot be written.
pub fn run(args: &LearnArgs) -> anyhow::Result<Outcome> {
    let mut flights = Vec::with_capacity(args.logs.len());
    for log in &args.logs {
        let flight = match read_flight_at(log, args.rate) {
            Ok(f) => f,
            Err(ReadError::NoRows { problems, .. }) => {
                for p in &problems {
                    eprintln!("radd: {}", sanitize(p));
                }
                anyhow::bail!("{}: no rows", log.display());
            }
            Err(e) => return Err(e.into()),
        };
        for p in &flight.problems {
            eprintln!("radd: {}", sanitize(p));
        }
        flights.push(flight);
    }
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
        "radd: learnt {} rules and the ensemble from {rows} rows of {n} flight{} of {}; wrote {name}",
        learnt.rules.len(),
        if n == 1 { "" } else { "s" },
        sanitize(&learnt.vehicle.describe()),
    );
    Ok(Outcome::Fine)
}

//! `radd mine`: range rules mined from normal flights.

use radd_core::judge::profile::LEARN_RATE_HZ;
use radd_core::judge::rules::mine::{self, MineConfig, MineConfigError};
use radd_core::telemetry::Field;
use radd_core::text::count;

use super::outcome::Outcome;
use super::stream::read_flights;
use crate::cli::MineArgs;

/// # Errors
/// A setting out of range, a log that cannot be read or has no rows, or the rules file
/// cannot be written.
pub fn run(args: &MineArgs) -> anyhow::Result<Outcome> {
    let mut config = MineConfig {
        bins: args.bins,
        min_support: args.min_support,
        min_confidence: args.min_confidence,
        margin: args.margin,
        jackknife: args.jackknife,
        min_flights: args.min_flights,
        ..Default::default()
    };
    for spec in &args.floors {
        let parsed = spec
            .split_once('=')
            .and_then(|(u, v)| v.trim().parse::<f64>().ok().map(|v| (u.trim(), v)));
        match parsed {
            Some((unit, v)) if v.is_finite() && v >= 0.0 => config.set_floor(unit, v),
            _ => {
                anyhow::bail!("--floor {spec}: expected UNIT=VALUE with VALUE >= 0, e.g. rad=0.05")
            }
        }
    }
    if let Some(names) = &args.fields {
        config.fields = names
            .iter()
            .map(|n| {
                Field::from_name(n).ok_or_else(|| anyhow::anyhow!("--fields: unknown field `{n}`"))
            })
            .collect::<anyhow::Result<_>>()?;
    }
    config
        .validate()
        .map_err(|e| anyhow::anyhow!(flag_message(e)))?;
    let flights = read_flights(&args.logs, LEARN_RATE_HZ, args.problems.verbose)?;
    let command = mine::command_line(&args.logs, &args.output.display().to_string(), &config);
    let mined = mine::mine(&flights, &config, &command);
    let text = mine::to_toml(&mined);
    std::fs::write(&args.output, text)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.output.display()))?;
    eprintln!(
        "radd: {} from {} written to {}",
        count(mined.rules.len() as u64, "rule", "rules"),
        count(flights.len() as u64, "flight", "flights"),
        args.output.display()
    );
    Ok(Outcome::Fine)
}

/// The setting named as its flag: `min_confidence must …` → `--min-confidence must …`.
fn flag_message(e: MineConfigError) -> String {
    let text = e.to_string();
    let key = e.key();
    let rest = text.strip_prefix(key).unwrap_or(&text);
    format!("--{}{rest}", key.replace('_', "-"))
}

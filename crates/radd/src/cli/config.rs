//! Config layering for `radd watch`: a TOML file (`--config`) under the command line,
//! every key spelt as its flag with `_`; a flag given on the command line wins.

use std::path::{Path, PathBuf};

use radd_core::files;
use serde::Deserialize;

use super::WatchArgs;
use super::parse;
use crate::notify::Notify;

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
    pub min_severity: Option<radd_core::judge::severity::Severity>,
    pub rules: Option<Vec<PathBuf>>,
    pub model: Option<PathBuf>,
    pub profile: Option<PathBuf>,
    /// Rows (`7`) or seconds (`"2s"`).
    pub window: Option<WindowSetting>,
    pub threshold: Option<f64>,
    pub hysteresis: Option<f64>,
    pub rate: Option<f64>,
    pub no_request: Option<bool>,
    /// Seconds, or `"forever"`.
    pub reconnect_for: Option<ReconnectSetting>,
    /// Seconds.
    pub silence: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum WindowSetting {
    Rows(usize),
    Text(String),
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum ReconnectSetting {
    Seconds(f64),
    Word(String),
}

impl ReconnectSetting {
    /// As `--reconnect-for` spells it.
    pub fn as_arg(&self) -> String {
        match self {
            ReconnectSetting::Seconds(s) => s.to_string(),
            ReconnectSetting::Word(w) => w.clone(),
        }
    }
}

impl WatchConfig {
    /// Reads the file (as every config file, within [`files::MAX_CONFIG_BYTES`]);
    /// relative paths in it become relative to it.
    ///
    /// # Errors
    /// The file cannot be read or parsed.
    pub fn load(path: &Path) -> anyhow::Result<WatchConfig> {
        let text = files::read_capped(path, files::MAX_CONFIG_BYTES, "a watch config")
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
        cfg.profile.as_mut().map(rebase);
        if let Some(r) = cfg.rules.as_mut() {
            r.iter_mut().for_each(rebase);
        }
        Ok(cfg)
    }

    /// Parses the TOML; errors name the line and column (toml's message does).
    ///
    /// # Errors
    /// Bad TOML, an unknown key or a value of the wrong type.
    pub fn parse(text: &str) -> Result<WatchConfig, toml::de::Error> {
        toml::from_str(text)
    }
}

/// Fills every setting not given on the command line from `--config`.
///
/// # Errors
/// The file cannot be read, or a value in it is out of range.
pub fn apply_watch_config(args: &mut WatchArgs, m: &clap::ArgMatches) -> anyhow::Result<()> {
    let Some(path) = &args.config else {
        return Ok(());
    };
    let cfg = WatchConfig::load(path)?;
    let from_file = |id: &str| m.value_source(id) != Some(clap::parser::ValueSource::CommandLine);
    let bad = |key: &str, e: String| anyhow::anyhow!("{}: {key}: {e}", path.display());
    macro_rules! take {
        ($key:literal, $field:expr, $value:expr) => {
            if from_file($key) {
                if let Some(v) = $value {
                    $field = v;
                }
            }
        };
    }
    take!("notify", args.notify, cfg.notify);
    take!("sysid", args.sysid, cfg.sysid);
    take!("compid", args.compid, cfg.compid);
    take!("on_alert", args.on_alert, cfg.on_alert.map(Some));
    take!(
        "on_alert_timeout",
        args.on_alert_timeout,
        cfg.on_alert_timeout
    );
    take!("alerts_log", args.alerts_log, cfg.alerts_log.map(Some));
    take!("min_severity", args.min_severity, cfg.min_severity);
    take!("rules", args.judge.rules, cfg.rules);
    take!("model", args.judge.model, cfg.model.map(Some));
    take!("profile", args.judge.profile, cfg.profile.map(Some));
    let window = match cfg.window {
        Some(WindowSetting::Rows(n)) => Some(radd_core::judge::window::WindowLength::Rows(n)),
        Some(WindowSetting::Text(t)) => {
            Some(radd_core::judge::window::WindowLength::parse(&t).map_err(|e| bad("window", e))?)
        }
        None => None,
    };
    take!("window", args.judge.window, window.map(Some));
    take!("threshold", args.judge.threshold, cfg.threshold);
    take!(
        "hysteresis",
        args.judge.hysteresis,
        cfg.hysteresis.map(Some)
    );
    take!("no_request", args.src.no_request, cfg.no_request);
    let rate = cfg
        .rate
        .map(|r| parse::rate(&r.to_string()).map_err(|e| bad("rate", e)));
    take!("rate", args.src.rate, rate.transpose()?.map(Some));
    let reconnect = cfg
        .reconnect_for
        .map(|r| parse::reconnect_for(&r.as_arg()).map_err(|e| bad("reconnect_for", e)));
    take!(
        "reconnect_for",
        args.src.reconnect_for,
        reconnect.transpose()?.map(Some)
    );
    let silence = cfg
        .silence
        .map(|r| parse::silence(&r.to_string()).map_err(|e| bad("silence", e)));
    take!("silence", args.src.silence, silence.transpose()?);
    if args.judge.model.is_some() && args.judge.profile.is_some() {
        anyhow::bail!(
            "{}: a model and a profile are both given (file or flags); a profile carries its own model",
            path.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::notify::{DEFAULT_COMPID, DEFAULT_SYSID};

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
            Some(ReconnectSetting::Word("forever".into()))
        );
        assert_eq!(cfg.window, Some(WindowSetting::Rows(7)));
        let e = WatchConfig::parse("notfy = []\n").unwrap_err().to_string();
        assert!(e.contains("notfy") && e.contains("line 1"), "{e}");
        let e = WatchConfig::parse("sysid = 300\n").unwrap_err().to_string();
        assert!(e.contains("sysid") || e.contains("300"), "{e}");
        let cfg = WatchConfig::parse("reconnect_for = 30\n").unwrap();
        assert_eq!(cfg.reconnect_for.unwrap().as_arg(), "30");
    }

    #[test]
    fn the_example_config_parses() {
        let cfg = WatchConfig::parse(include_str!("../../../../examples/watch.toml")).unwrap();
        assert_eq!(cfg.notify, Some(vec![Notify::Statustext]));
        assert_eq!(
            (cfg.sysid, cfg.compid),
            (Some(DEFAULT_SYSID), Some(DEFAULT_COMPID))
        );
        assert_eq!(cfg.on_alert_timeout, Some(10.0));
        assert_eq!(
            cfg.reconnect_for,
            Some(ReconnectSetting::Word("forever".into()))
        );
        assert_eq!(cfg.silence, Some(3.0));
    }
}

//! Every key of the screen in one table: what it does and how the help says it. The key
//! handling ([`action`]), the help overlay, the help line's hints and the key table of the
//! docs ([`markdown`]) are all read from here.

use ratatui::crossterm::event::KeyCode;

/// What a key does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    Down,
    Up,
    First,
    Last,
    PageDown,
    PageUp,
    HalfPageDown,
    HalfPageUp,
    NextAnomaly,
    PreviousAnomaly,
    NextAlert,
    PreviousAlert,
    /// The next row with an autopilot message of severity warning or worse.
    NextWarning,
    PreviousWarning,
    /// The `:` prompt: a time to go to, or a filter.
    Command,
    Search,
    NextMatch,
    PreviousMatch,
    RaiseThreshold,
    LowerThreshold,
    LongerWindow,
    ShorterWindow,
    OnlyAnomalous,
    /// Only rows of the selected row's phase.
    OnlyPhase,
    ClearFilter,
    DetailsDown,
    DetailsUp,
    /// The selected row in full, on the whole screen.
    Describe,
    /// The plot of the signals behind the selected row's verdict, in place of the details.
    Plot,
    NextPlot,
    PreviousPlot,
    /// A shorter / longer stretch of time in the plot.
    ZoomIn,
    ZoomOut,
    /// The input's problems, with times.
    Problems,
    Freeze,
    /// A live link that is down: try again now instead of waiting out the back-off.
    Reconnect,
    NextTheme,
    Help,
    /// Clears the filter, or quits when there is none (overlays close before keys act).
    Back,
    Quit,
}

/// Which modifier a binding asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ctrl {
    /// With or without Ctrl.
    Either,
    With,
    Without,
}

/// A key and the Ctrl it needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Key {
    pub code: KeyCode,
    pub ctrl: Ctrl,
}

const fn ch(c: char) -> Key {
    Key {
        code: KeyCode::Char(c),
        ctrl: Ctrl::Either,
    }
}

const fn ctrl(c: char) -> Key {
    Key {
        code: KeyCode::Char(c),
        ctrl: Ctrl::With,
    }
}

const fn plain(c: char) -> Key {
    Key {
        code: KeyCode::Char(c),
        ctrl: Ctrl::Without,
    }
}

const fn code(code: KeyCode) -> Key {
    Key {
        code,
        ctrl: Ctrl::Either,
    }
}

/// One line of the help: the keys as it writes them, what they do, and what each key
/// is bound to.
#[derive(Debug, Clone, Copy)]
pub struct Entry {
    pub keys: &'static str,
    pub help: &'static str,
    pub bindings: &'static [(Key, Action)],
}

use Action as A;

/// The keys, in the order the help lists them. Lnav, less, visidata and bottom agree on
/// most of them (`j/k`, `g/G`, `/ n N`, `?`, `q`); `e/E` is lnav's next error, `w/W` its
/// next warning, `:` a jump as in less and vim, `f` bottom's freeze, Enter k9s's
/// describe.
pub const KEYMAP: &[Entry] = &[
    Entry {
        keys: "j / k, ↓ / ↑",
        help: "next / previous row",
        bindings: &[
            (ch('j'), A::Down),
            (code(KeyCode::Down), A::Down),
            (ch('k'), A::Up),
            (code(KeyCode::Up), A::Up),
        ],
    },
    Entry {
        keys: "g / G, Home / End",
        help: "first / last row",
        bindings: &[
            (ch('g'), A::First),
            (code(KeyCode::Home), A::First),
            (ch('G'), A::Last),
            (code(KeyCode::End), A::Last),
        ],
    },
    Entry {
        keys: "PgDn / PgUp, Space",
        help: "one page down / up",
        bindings: &[
            (code(KeyCode::PageDown), A::PageDown),
            (ch(' '), A::PageDown),
            (ctrl('f'), A::PageDown),
            (code(KeyCode::PageUp), A::PageUp),
            (ctrl('b'), A::PageUp),
        ],
    },
    Entry {
        keys: "^d / ^u",
        help: "half a page down / up",
        bindings: &[(ctrl('d'), A::HalfPageDown), (ctrl('u'), A::HalfPageUp)],
    },
    Entry {
        keys: "e / E",
        help: "next / previous anomalous row",
        bindings: &[(ch('e'), A::NextAnomaly), (ch('E'), A::PreviousAnomaly)],
    },
    Entry {
        keys: "a / A",
        help: "next / previous alert",
        bindings: &[(ch('a'), A::NextAlert), (ch('A'), A::PreviousAlert)],
    },
    Entry {
        keys: "w / W",
        help: "next / previous autopilot warning (or worse)",
        bindings: &[
            (plain('w'), A::NextWarning),
            (plain('W'), A::PreviousWarning),
        ],
    },
    Entry {
        keys: "Enter",
        help: "describe the row: rules, votes, alert, messages",
        bindings: &[(code(KeyCode::Enter), A::Describe)],
    },
    Entry {
        keys: "s",
        help: "plot the verdict's signals",
        bindings: &[(plain('s'), A::Plot)],
    },
    Entry {
        keys: "c / C",
        help: "next / previous plot of signals",
        bindings: &[(plain('c'), A::NextPlot), (plain('C'), A::PreviousPlot)],
    },
    Entry {
        keys: "z / Z",
        help: "zoom the plot in / out",
        bindings: &[(plain('z'), A::ZoomIn), (plain('Z'), A::ZoomOut)],
    },
    Entry {
        keys: ":plot F",
        help: "plot field or group F",
        bindings: &[],
    },
    Entry {
        keys: "} / {",
        help: "scroll the details down / up",
        bindings: &[(ch('}'), A::DetailsDown), (ch('{'), A::DetailsUp)],
    },
    Entry {
        keys: ": then 1:37",
        help: "go to a time (m:ss.s, h:mm:ss or seconds)",
        bindings: &[(ch(':'), A::Command)],
    },
    Entry {
        keys: "o / p, x",
        help: "only anomalous rows / this phase; clear",
        bindings: &[
            (plain('o'), A::OnlyAnomalous),
            (plain('p'), A::OnlyPhase),
            (plain('x'), A::ClearFilter),
        ],
    },
    Entry {
        keys: ":rule R, :model M",
        help: "only rows breaking rule R / flagged by model M",
        bindings: &[],
    },
    Entry {
        keys: "/ then n / N",
        help: "search time, phase, mode, rules, models, text",
        bindings: &[
            (ch('/'), A::Search),
            (ch('n'), A::NextMatch),
            (ch('N'), A::PreviousMatch),
        ],
    },
    Entry {
        keys: "] + / [ -",
        help: "raise / lower the window threshold",
        bindings: &[
            (ch(']'), A::RaiseThreshold),
            (ch('+'), A::RaiseThreshold),
            (ch('='), A::RaiseThreshold),
            (ch('['), A::LowerThreshold),
            (ch('-'), A::LowerThreshold),
        ],
    },
    Entry {
        keys: "> / <",
        help: "longer / shorter window",
        bindings: &[
            (ch('>'), A::LongerWindow),
            (ch('.'), A::LongerWindow),
            (ch('<'), A::ShorterWindow),
            (ch(','), A::ShorterWindow),
        ],
    },
    Entry {
        keys: "f / r",
        help: "freeze / follow; reconnect now (live)",
        bindings: &[(plain('f'), A::Freeze), (plain('r'), A::Reconnect)],
    },
    Entry {
        keys: "P",
        help: "problems: input damage, link errors, reboots",
        bindings: &[(ch('P'), A::Problems)],
    },
    Entry {
        keys: "t",
        help: "next theme",
        bindings: &[(ch('t'), A::NextTheme)],
    },
    Entry {
        keys: "mouse",
        help: "wheel scrolls, click selects",
        bindings: &[],
    },
    Entry {
        keys: "?",
        help: "this help",
        bindings: &[(ch('?'), A::Help)],
    },
    Entry {
        keys: "q, ^c",
        help: "quit (q in a view closes the view)",
        bindings: &[(ch('q'), A::Quit), (ctrl('c'), A::Quit)],
    },
    Entry {
        keys: "Esc",
        help: "close the view, clear the filter, or quit",
        bindings: &[(code(KeyCode::Esc), A::Back)],
    },
];

/// The help line's hints, in the order it shows them while they fit. The freeze hint is
/// for live views only; the theme's hint is followed by the theme's name.
pub const HINTS: &[(Action, &str)] = &[
    (A::Quit, "q quit"),
    (A::Help, "? help"),
    (A::Freeze, "f freeze"),
    (A::Down, "j/k move"),
    (A::NextAnomaly, "e/E anomaly"),
    (A::NextAlert, "a/A alert"),
    (A::Describe, "Enter describe"),
    (A::OnlyAnomalous, "o/p/x filter"),
    (A::RaiseThreshold, "[/] threshold"),
    (A::LongerWindow, "</> window"),
    (A::Search, "/ search"),
    (A::NextTheme, "t theme"),
];

/// What `code` (with Ctrl held or not) does, if anything.
pub fn action(code: KeyCode, ctrl_held: bool) -> Option<Action> {
    KEYMAP
        .iter()
        .flat_map(|e| e.bindings)
        .find(|(k, _)| {
            k.code == code
                && match k.ctrl {
                    Ctrl::Either => true,
                    Ctrl::With => ctrl_held,
                    Ctrl::Without => !ctrl_held,
                }
        })
        .map(|(_, a)| *a)
}

/// The key table as Markdown, for the docs.
pub fn markdown() -> String {
    let mut s = String::from("| keys | what they do |\n|---|---|\n");
    for e in KEYMAP {
        let keys: Vec<String> = e
            .keys
            .split(", ")
            .map(|k| format!("`{}`", k.replace('|', "\\|")))
            .collect();
        s.push_str(&format!("| {} | {} |\n", keys.join(", "), e.help));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_key_is_bound_twice() {
        let all: Vec<&(Key, Action)> = KEYMAP.iter().flat_map(|e| e.bindings).collect();
        for (i, (a, _)) in all.iter().enumerate() {
            for (b, _) in &all[i + 1..] {
                let overlap = a.code == b.code
                    && (a.ctrl == b.ctrl || a.ctrl == Ctrl::Either || b.ctrl == Ctrl::Either);
                assert!(!overlap, "{a:?} and {b:?}");
            }
        }
    }

    #[test]
    fn every_hint_names_a_bound_action_and_ctrl_picks_the_binding() {
        for (a, _) in HINTS {
            assert!(
                KEYMAP.iter().flat_map(|e| e.bindings).any(|(_, b)| b == a),
                "{a:?}"
            );
        }
        assert_eq!(action(KeyCode::Char('f'), true), Some(Action::PageDown));
        assert_eq!(action(KeyCode::Char('f'), false), Some(Action::Freeze));
        assert_eq!(action(KeyCode::Char('d'), false), None);
        assert_eq!(action(KeyCode::Char('j'), true), Some(Action::Down));
    }
}

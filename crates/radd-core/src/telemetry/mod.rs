//! The canonical row and how telemetry becomes rows.

pub mod assemble;
pub mod clock;
pub mod derived;
pub mod field;
pub mod mapping;
pub mod row;
pub mod span;
pub mod statustext;
pub mod swing;
pub mod watchdog;

pub use assemble::{Assembler, AssemblerConfig, ClockStats, DEFAULT_RATE_HZ, Notice};
pub use field::{Combine, FIELDS, Field, FieldInfo};
pub use row::{Latency, MessageGap, Phase, Row, TextEvent};
pub use watchdog::Silence;

/// Standard gravity, m/s/s: what ArduPilot's accelerations in g are multiples of.
pub const STANDARD_GRAVITY: f64 = 9.806_65;

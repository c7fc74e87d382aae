//! Judging rows: the [`rules`] checked on each row, the five-model [`ensemble`]'s vote, the
//! decision [`matrix`] combining them, and the alert [`window`]; [`engine`] wires them;
//! [`summary`] says an alert in words and [`signals`] picks what to plot behind it. A
//! vehicle [`profile`] carries the rules and ensemble learnt on one vehicle.

pub mod engine;
pub mod ensemble;
pub mod matrix;
pub mod profile;
pub mod rules;
pub mod severity;
pub mod signals;
pub mod summary;
pub mod window;

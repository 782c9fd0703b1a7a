//! The exact kernel: orientation and composite predicates in a filtered and
//! an exact mode with the arithmetic behind them (floating-point
//! expansions, intervals, balls), and exactly represented points and linear
//! forms. Everything else in the crate decides through it.

pub mod exact;
pub mod predicates;

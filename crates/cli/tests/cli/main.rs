//! The `blimp` command end to end: each module runs the built binary the way
//! a user or a script does and checks what it prints, writes and exits with.
//!
//! One test binary rather than one per file: cargo runs test binaries one
//! after another, and the slow tests here mostly wait (flights paced in wall
//! time over loopback, simulated flights in a child process), so in one
//! binary they wait side by side on the test harness's threads.

mod common;

mod bench;
mod cache;
mod eval;
mod exit_codes;
mod experiment;
mod flags;
mod identify;
mod json;
mod learn;
mod link;
mod mavlink;
mod outputs;
mod pipe;
mod readme;
mod runs;
mod shard;
mod sim;

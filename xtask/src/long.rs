//! `cargo xtask long`: the property tests with many more cases than CI runs.
//!
//! CI keeps each property test's case count small enough for the suite to
//! stay fast (the accel conformance test 160 cases, the wedge reference test
//! 1 500, …). This task runs the workspace's tests (not xtask's own) once more
//! with every count multiplied by `--scale`: the tests with an explicit count
//! read `PENUMBRA_TEST_SCALE`, those on proptest's default read
//! `PROPTEST_CASES` (256 × scale). Same test profile as `cargo test`, so a
//! build made for CI is reused.

use std::process::Command;
use std::time::Instant;

/// The default multiplier: about ten CI runs of the property tests.
const DEFAULT_SCALE: u32 = 10;

/// The largest multiplier accepted (beyond it a run takes days).
const MAX_SCALE: u32 = 1000;

/// Options of the long task.
#[derive(Debug, PartialEq, clap::Args)]
pub struct Options {
    /// Case-count multiplier (1 to 1000).
    #[arg(long, value_name = "N", default_value_t = DEFAULT_SCALE, value_parser = scale_in_range)]
    pub scale: u32,
    /// Passed on to `cargo test` (test-name filters, `--test suite`, …), after `--`.
    #[arg(last = true, value_name = "CARGO-TEST-ARGS")]
    pub test_args: Vec<String>,
}

fn scale_in_range(v: &str) -> Result<u32, String> {
    v.parse()
        .ok()
        .filter(|k| (1..=MAX_SCALE).contains(k))
        .ok_or(format!("invalid `{v}` (an integer from 1 to {MAX_SCALE})"))
}

#[cfg(test)]
impl Options {
    /// Parses the arguments after `long` (as `cargo xtask long` does).
    pub fn parse(args: &[String]) -> Result<Options, String> {
        crate::parse_task_args("long", args)
    }
}

impl Options {
    /// The `cargo test` command this runs, without the cargo binary.
    pub fn cargo_args(&self) -> Vec<String> {
        let mut v: Vec<String> = ["test", "--workspace", "--exclude", "xtask"].map(String::from).to_vec();
        v.extend(self.test_args.iter().cloned());
        v
    }

    /// The environment that scales the case counts.
    pub fn env(&self) -> [(&'static str, String); 2] {
        [("PENUMBRA_TEST_SCALE", self.scale.to_string()), ("PROPTEST_CASES", (256 * self.scale).to_string())]
    }
}

/// Runs the task; returns the exit code (that of `cargo test`).
pub fn run(root: &std::path::Path, opts: &Options) -> i32 {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let env = opts.env();
    let shown: Vec<String> = env.iter().map(|(k, v)| format!("{k}={v}")).collect();
    println!("long run: {} cargo {}", shown.join(" "), opts.cargo_args().join(" "));
    let start = Instant::now();
    let status = Command::new(&cargo).args(opts.cargo_args()).envs(env).current_dir(root).status();
    let secs = start.elapsed().as_secs_f64();
    match status {
        Ok(s) if s.success() => {
            println!("long run: scale {} passed in {secs:.0} s", opts.scale);
            0
        }
        Ok(s) => {
            eprintln!("long run: scale {} FAILED after {secs:.0} s ({s})", opts.scale);
            s.code().unwrap_or(1)
        }
        Err(e) => {
            eprintln!("error: cannot run {}: {e}", cargo.to_string_lossy());
            3
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(s: &[&str]) -> Vec<String> {
        s.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn options_scale_the_cases_and_pass_test_arguments_on() {
        let o = Options::parse(&[]).unwrap();
        assert_eq!(o, Options { scale: 10, test_args: vec![] });
        assert_eq!(o.env(), [("PENUMBRA_TEST_SCALE", "10".into()), ("PROPTEST_CASES", "2560".into())]);
        let o = Options::parse(&args(&["--scale", "3", "--", "--test", "suite", "conformance"])).unwrap();
        assert_eq!(o.scale, 3);
        assert_eq!(
            o.cargo_args(),
            args(&["test", "--workspace", "--exclude", "xtask", "--test", "suite", "conformance"])
        );
    }

    #[test]
    fn bad_options_are_named() {
        for (bad, msg) in [
            (&["--scale"][..], "--scale"),
            (&["--scale", "0"], "invalid `0`"),
            (&["--scale", "1001"], "invalid `1001`"),
            (&["--scale", "x"], "invalid `x`"),
            (&["--fast"], "'--fast'"),
        ] {
            let e = Options::parse(&args(bad)).unwrap_err();
            assert!(e.contains(msg), "{bad:?}: {e}");
        }
    }
}

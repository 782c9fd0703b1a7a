//! The memory limit of a run (`--max-memory`): a watcher thread that reads
//! the process's resident memory every few milliseconds and, once it passes
//! the limit, stops the process with an error naming the phase it was in —
//! so a scene too large for the machine ends with a message and exit code
//! 10, not with the system's out-of-memory killer or an allocation abort.
//!
//! The watch is of resident memory (Linux: `VmRSS` of `/proc/self/status`),
//! not of allocations: memory that is reserved but not yet touched does not
//! count until it is written, and a run can pass the limit by what it
//! touches in one polling interval (a few hundred MB at most) before it is
//! stopped. Where the system has no `/proc`, the guard does nothing.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// How often the watcher reads the resident memory.
const POLL: Duration = Duration::from_millis(10);

/// The exit code of a run stopped by its memory limit.
pub const EXIT_MEMORY: i32 = 10;

/// The process's resident memory in bytes (Linux: `VmRSS`; `None` where
/// that is not available).
pub fn resident_memory() -> Option<u64> {
    status_kb("VmRSS:").map(|kb| kb * 1024)
}

/// A `kB` field of `/proc/self/status` (`key` with its colon).
pub(crate) fn status_kb(key: &str) -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(key))?;
    line[key.len()..].trim().trim_end_matches("kB").trim().parse().ok()
}

/// The default limit: 85 % of the memory the process may use — the
/// machine's (`MemTotal`) or, when lower, its control group's
/// (`memory.max`); `None` where neither is known.
pub fn default_limit() -> Option<u64> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok();
    let total = meminfo.as_deref().and_then(|m| {
        let line = m.lines().find(|l| l.starts_with("MemTotal:"))?;
        line["MemTotal:".len()..].trim().trim_end_matches("kB").trim().parse::<u64>().ok().map(|kb| kb * 1024)
    });
    let group = std::fs::read_to_string("/sys/fs/cgroup/memory.max").ok().and_then(|s| s.trim().parse::<u64>().ok());
    let usable = match (total, group) {
        (Some(t), Some(g)) => t.min(g),
        (t, g) => t.or(g)?,
    };
    Some(usable / 100 * 85)
}

/// Parses a memory size: bytes, or a number with `K`, `M`, `G` or `T`
/// (powers of 1024; `KB`, `MiB`, … accepted too), e.g. `4G`, `1.5G`, `512M`.
pub fn parse_size(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let split = t.find(|c: char| c.is_ascii_alphabetic()).unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let shift = match unit.to_ascii_uppercase().as_str() {
        "" | "B" => 0,
        "K" | "KB" | "KIB" => 10,
        "M" | "MB" | "MIB" => 20,
        "G" | "GB" | "GIB" => 30,
        "T" | "TB" | "TIB" => 40,
        _ => return Err(format!("invalid size `{s}`: expected a number with K, M, G or T")),
    };
    let x: f64 = num.trim().parse().map_err(|_| format!("invalid size `{s}`: expected a number with K, M, G or T"))?;
    let bytes = x * (1u64 << shift) as f64;
    if !(bytes.is_finite() && bytes >= 1.0 && bytes < 2f64.powi(63)) {
        return Err(format!("invalid size `{s}`: must be at least one byte"));
    }
    Ok(bytes as u64)
}

/// A size in GiB with two decimals (below 1 GiB in MiB with one).
pub fn gib(bytes: u64) -> String {
    if bytes >= 1 << 30 {
        format!("{:.2} GiB", bytes as f64 / (1u64 << 30) as f64)
    } else {
        format!("{:.1} MiB", bytes as f64 / (1u64 << 20) as f64)
    }
}

/// Why a run was stopped: its resident memory passed the limit.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "resident memory {} passed --max-memory {} during {phase}: the scene needs more memory than allowed \
     (raise --max-memory, run fewer classes with --classes, or split the scene)",
    gib(*resident),
    gib(*limit)
)]
pub struct MemoryExceeded {
    /// The resident memory seen, bytes.
    pub resident: u64,
    /// The limit, bytes.
    pub limit: u64,
    /// What the run was doing.
    pub phase: String,
}

/// The check the watcher makes.
pub fn check(resident: u64, limit: u64, phase: &str) -> Result<(), MemoryExceeded> {
    if resident > limit { Err(MemoryExceeded { resident, limit, phase: phase.to_string() }) } else { Ok(()) }
}

struct Shared {
    limit: u64,
    phase: Mutex<String>,
    done: AtomicBool,
}

/// A running watch (see the module); stops watching when dropped.
pub struct MemoryGuard {
    shared: Arc<Shared>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl MemoryGuard {
    /// Starts watching (checking once before it returns): once the resident
    /// memory passes `limit` bytes, the process prints the
    /// [`MemoryExceeded`] error and exits with [`EXIT_MEMORY`].
    pub fn start(limit: u64, phase: &str) -> MemoryGuard {
        let shared = Arc::new(Shared { limit, phase: Mutex::new(phase.to_string()), done: AtomicBool::new(false) });
        let poll = |s: &Shared| {
            let Some(resident) = resident_memory() else { return false };
            let phase = s.phase.lock().map(|p| p.clone()).unwrap_or_default();
            if let Err(e) = check(resident, s.limit, &phase) {
                eprintln!("\nerror: {e}");
                std::process::exit(EXIT_MEMORY);
            }
            true
        };
        let watched = poll(&shared);
        let watch = shared.clone();
        let thread = watched
            .then(|| {
                std::thread::Builder::new()
                    .name("memory-guard".into())
                    .spawn(move || {
                        while !watch.done.load(Ordering::Relaxed) && poll(&watch) {
                            std::thread::sleep(POLL);
                        }
                    })
                    .ok()
            })
            .flatten();
        MemoryGuard { shared, thread }
    }

    /// Names the phase the run is in now (for the error).
    pub fn set_phase(&self, phase: impl Into<String>) {
        if let Ok(mut p) = self.shared.phase.lock() {
            *p = phase.into();
        }
    }

    /// The limit, bytes.
    pub fn limit(&self) -> u64 {
        self.shared.limit
    }
}

impl Drop for MemoryGuard {
    fn drop(&mut self) {
        self.shared.done.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_with_binary_units_and_bad_ones_are_named() {
        assert_eq!(parse_size("4096").unwrap(), 4096);
        assert_eq!(parse_size("4G").unwrap(), 4 << 30);
        assert_eq!(parse_size("1.5g").unwrap(), 3 << 29);
        assert_eq!(parse_size("512MiB").unwrap(), 512 << 20);
        assert_eq!(parse_size(" 2 T ").unwrap(), 2 << 40);
        for bad in ["", "G", "-1G", "0", "4X", "nanG", "1e300G"] {
            let e = parse_size(bad).unwrap_err();
            assert!(e.contains(&format!("`{bad}`")), "{e}");
        }
    }

    #[test]
    fn the_check_names_the_phase_and_both_sizes() {
        assert_eq!(check(1 << 30, 1 << 30, "x"), Ok(()));
        let e = check(3 << 30, 2 << 30, "EEE enumeration").unwrap_err();
        let text = e.to_string();
        assert!(text.contains("3.00 GiB") && text.contains("--max-memory 2.00 GiB"), "{text}");
        assert!(text.contains("during EEE enumeration"), "{text}");
    }

    #[test]
    fn memory_is_read_on_linux_and_the_default_is_below_the_machine() {
        if std::path::Path::new("/proc/self/status").exists() {
            let r = resident_memory().unwrap();
            assert!(r > 0);
            let limit = default_limit().unwrap();
            assert!(limit > r, "{limit} <= {r}");
        }
    }
}

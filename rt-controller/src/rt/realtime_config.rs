//! Start-up configuration of the real-time control thread: PREEMPT_RT check,
//! `mlockall`, SCHED_FIFO priority, CPU affinity and stack prefaulting.
//!
//! This mirrors libfranka's `RealtimeConfig`: `Enforce` refuses to run when
//! the machine cannot give real-time guarantees (the right choice on the robot
//! workstation, where a missed 1 ms deadline drops torque packets), `Ignore`
//! applies what it can and lists the rest as warnings (the right choice on a
//! development machine or in CI, where the lockstep simulation does not care).
//!
//! Everything here runs once at start-up, before the control loop, so it may
//! allocate (warnings are `String`s). Nothing here logs: the caller decides
//! (see [`RealtimeReport::log`]), so this module stays usable from any thread.

use std::fmt;
use std::io;

use serde::{Deserialize, Serialize};

/// Lowest SCHED_FIFO priority Linux accepts.
pub const MIN_FIFO_PRIORITY: i32 = 1;
/// Highest SCHED_FIFO priority Linux accepts (what libfranka uses).
pub const MAX_FIFO_PRIORITY: i32 = 99;
/// Default stack prefault size: comfortably more than the control loop's
/// deepest call chain, small enough to be free at start-up.
pub const DEFAULT_PREFAULT_STACK_BYTES: usize = 512 * 1024;
/// Upper bound on `prefault_stack_bytes`: prefaulting more than the thread's
/// stack overflows it, and [`crate::rt::spawn_rt_thread`] sizes its stack from
/// this value, so a typo must not ask for gigabytes.
pub const MAX_PREFAULT_STACK_BYTES: usize = 64 * 1024 * 1024;
/// Number of CPUs a Linux `cpu_set_t` can name (glibc's `CPU_SETSIZE`).
pub const MAX_CPUS: usize = 1024;

/// Path whose content is `1` on a PREEMPT_RT kernel.
pub const SYS_KERNEL_REALTIME: &str = "/sys/kernel/realtime";

/// What to do when the machine cannot give real-time guarantees.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RealtimeMode {
    /// Every failed step is an error (libfranka's `kEnforce`); use on the robot.
    Enforce,
    /// Failed steps become warnings and the thread runs anyway (libfranka's
    /// `kIgnore`); the default, because development machines and CI are not
    /// real-time.
    #[default]
    Ignore,
}

/// Real-time settings for the control thread (the `[realtime]` table of the
/// controller's configuration).
///
/// Deserialisation validates the values (priority range, CPU indices, prefault
/// size) and rejects unknown keys, so a typo in a config file is an error,
/// not a silently ignored setting. Missing keys take the defaults.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "RawRealtimeConfig")]
pub struct RealtimeConfig {
    /// Enforce or ignore failures (default: ignore).
    pub mode: RealtimeMode,
    /// SCHED_FIFO priority, 1..=99 (default 99, like libfranka).
    pub priority: i32,
    /// CPUs to pin the control thread to; empty means no pinning.
    pub cpu_affinity: Vec<usize>,
    /// Lock all current and future pages in RAM (`mlockall(MCL_CURRENT |
    /// MCL_FUTURE)`) so the loop never takes a major page fault (default true).
    pub lock_memory: bool,
    /// Bytes of stack to touch at start-up so its page faults happen before
    /// the loop, not in it (default 512 KiB).
    pub prefault_stack_bytes: usize,
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        Self {
            mode: RealtimeMode::Ignore,
            priority: MAX_FIFO_PRIORITY,
            cpu_affinity: Vec::new(),
            lock_memory: true,
            prefault_stack_bytes: DEFAULT_PREFAULT_STACK_BYTES,
        }
    }
}

/// The on-disk shape, deserialised first and then validated into
/// [`RealtimeConfig`]; kept private so the validated type is the only one
/// callers see.
#[derive(Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawRealtimeConfig {
    mode: RealtimeMode,
    priority: i32,
    cpu_affinity: Vec<usize>,
    lock_memory: bool,
    prefault_stack_bytes: usize,
}

impl Default for RawRealtimeConfig {
    fn default() -> Self {
        let d = RealtimeConfig::default();
        Self {
            mode: d.mode,
            priority: d.priority,
            cpu_affinity: d.cpu_affinity,
            lock_memory: d.lock_memory,
            prefault_stack_bytes: d.prefault_stack_bytes,
        }
    }
}

impl TryFrom<RawRealtimeConfig> for RealtimeConfig {
    type Error = RealtimeError;

    fn try_from(raw: RawRealtimeConfig) -> Result<Self, Self::Error> {
        let config = Self {
            mode: raw.mode,
            priority: raw.priority,
            cpu_affinity: raw.cpu_affinity,
            lock_memory: raw.lock_memory,
            prefault_stack_bytes: raw.prefault_stack_bytes,
        };
        config.validate()?;
        Ok(config)
    }
}

/// What [`RealtimeConfig::apply_to_current_thread`] achieved.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct RealtimeReport {
    /// The kernel is PREEMPT_RT.
    pub preempt_rt: bool,
    /// `mlockall` succeeded.
    pub memory_locked: bool,
    /// The SCHED_FIFO priority the thread runs at, read back from the kernel;
    /// `None` when it still runs under the normal scheduler.
    pub fifo_priority: Option<i32>,
    /// CPUs the thread is pinned to, read back from the kernel; empty when no
    /// pinning was asked for or it failed.
    pub affinity: Vec<usize>,
    /// One line per step that failed in `Ignore` mode, each saying how to fix
    /// it. Empty in `Enforce` mode (failures are errors there).
    pub warnings: Vec<String>,
}

impl RealtimeReport {
    /// True when every step succeeded (no warnings).
    pub fn is_fully_realtime(&self) -> bool {
        self.warnings.is_empty()
    }

    /// Logs the outcome through `tracing`: one `warn!` per warning, one
    /// `info!` summary. Call it at start-up, never from inside the loop
    /// (formatting allocates).
    pub fn log(&self, thread: &str) {
        for w in &self.warnings {
            tracing::warn!(thread, "real-time set-up: {w}");
        }
        tracing::info!(
            thread,
            preempt_rt = self.preempt_rt,
            memory_locked = self.memory_locked,
            fifo_priority = ?self.fifo_priority,
            affinity = ?self.affinity,
            "real-time set-up done"
        );
    }
}

/// An OS error number with its symbolic name, for messages people can act on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Errno(pub i32);

impl Errno {
    /// The calling thread's current `errno`.
    fn last() -> Self {
        Self(io::Error::last_os_error().raw_os_error().unwrap_or(0))
    }

    /// The symbolic name (`EPERM`, ...) for the errors these calls return.
    pub fn name(self) -> &'static str {
        match self.0 {
            libc::EPERM => "EPERM",
            libc::ENOMEM => "ENOMEM",
            libc::EINVAL => "EINVAL",
            libc::EAGAIN => "EAGAIN",
            libc::ESRCH => "ESRCH",
            libc::EFAULT => "EFAULT",
            libc::ENOSYS => "ENOSYS",
            _ => "errno",
        }
    }
}

impl fmt::Display for Errno {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}: {}",
            self.name(),
            io::Error::from_raw_os_error(self.0)
        )
    }
}

/// Why the real-time set-up failed (or, in `Ignore` mode, the text of a
/// warning). Each message says what to do about it.
#[derive(Debug, thiserror::Error)]
pub enum RealtimeError {
    /// Priority outside 1..=99.
    #[error(
        "realtime priority {0} is out of range: SCHED_FIFO priorities are {MIN_FIFO_PRIORITY}..={MAX_FIFO_PRIORITY} (libfranka uses 99)"
    )]
    InvalidPriority(i32),
    /// A CPU index a `cpu_set_t` cannot hold.
    #[error("realtime cpu_affinity names CPU {0}, but Linux CPU sets hold CPUs 0..{MAX_CPUS}")]
    InvalidCpu(usize),
    /// `prefault_stack_bytes` above [`MAX_PREFAULT_STACK_BYTES`].
    #[error(
        "realtime prefault_stack_bytes {0} exceeds the maximum {MAX_PREFAULT_STACK_BYTES} (the loop needs well under 1 MiB)"
    )]
    PrefaultTooLarge(usize),
    /// The kernel is not PREEMPT_RT.
    #[error(
        "kernel is not PREEMPT_RT ({detail}): boot a PREEMPT_RT kernel (e.g. Debian's linux-image-rt-amd64) or set realtime mode = \"ignore\" for development"
    )]
    NotPreemptRt {
        /// What was found (content of /sys/kernel/realtime, uname version).
        detail: String,
    },
    /// `mlockall` failed.
    #[error(
        "mlockall(MCL_CURRENT|MCL_FUTURE) refused ({errno}; RLIMIT_MEMLOCK is {rlimit}): add `@realtime - memlock unlimited` to /etc/security/limits.d/99-realtime.conf and put the user in group `realtime` (log in again), or run with CAP_IPC_LOCK"
    )]
    MemoryLock {
        /// The error `mlockall` returned.
        errno: Errno,
        /// The soft RLIMIT_MEMLOCK, for the message.
        rlimit: String,
    },
    /// SCHED_FIFO was refused.
    #[error("SCHED_FIFO priority {priority} refused ({errno}): {hint}")]
    Scheduler {
        /// The priority asked for.
        priority: i32,
        /// The error `pthread_setschedparam` returned.
        errno: Errno,
        /// What to do, depending on the error.
        hint: String,
    },
    /// Pinning to the configured CPUs failed.
    #[error(
        "pinning the thread to CPUs {cpus:?} refused ({errno}): check that those CPUs are online and allowed for this process (`taskset -pc $$`, the cgroup's cpuset) or change realtime cpu_affinity"
    )]
    Affinity {
        /// The CPUs asked for.
        cpus: Vec<usize>,
        /// The error `sched_setaffinity` returned.
        errno: Errno,
    },
    /// The OS refused to create the thread.
    #[error("could not spawn real-time thread `{name}`: {source}")]
    Spawn {
        /// Thread name.
        name: String,
        /// The OS error.
        source: io::Error,
    },
    /// The thread died (panicked) before it reported its set-up.
    #[error("real-time thread `{name}` died during its set-up (it panicked)")]
    ThreadDied {
        /// Thread name.
        name: String,
    },
}

/// Whether this kernel is PREEMPT_RT, and what the decision was based on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PreemptRtStatus {
    /// True on a PREEMPT_RT kernel.
    pub preempt_rt: bool,
    /// Human-readable evidence, e.g. "/sys/kernel/realtime missing; uname
    /// version `#1 SMP PREEMPT_DYNAMIC`".
    pub detail: String,
}

/// Checks for a PREEMPT_RT kernel: `/sys/kernel/realtime` contains `1`, or
/// the uname version string contains `PREEMPT_RT` (older RT patch sets had no
/// sysfs file).
pub fn detect_preempt_rt() -> PreemptRtStatus {
    let (file_rt, file_detail) = match std::fs::read_to_string(SYS_KERNEL_REALTIME) {
        Ok(s) if s.trim() == "1" => (true, format!("{SYS_KERNEL_REALTIME} is 1")),
        Ok(s) => (false, format!("{SYS_KERNEL_REALTIME} is `{}`", s.trim())),
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            (false, format!("{SYS_KERNEL_REALTIME} missing"))
        }
        Err(e) => (false, format!("{SYS_KERNEL_REALTIME} unreadable: {e}")),
    };
    let version = uname_version();
    let uname_rt = version.contains("PREEMPT_RT");
    PreemptRtStatus {
        preempt_rt: file_rt || uname_rt,
        detail: format!("{file_detail}; uname version `{version}`"),
    }
}

/// The kernel's uname version string (`uname -v`).
fn uname_version() -> String {
    // SAFETY: utsname is a plain C struct of char arrays; all-zero is a valid
    // value, and uname() only writes into the buffer we pass.
    let mut u: libc::utsname = unsafe { std::mem::zeroed() };
    // SAFETY: `u` is a valid, writable utsname.
    if unsafe { libc::uname(&mut u) } != 0 {
        return String::from("unknown");
    }
    // The field is NUL-terminated by the kernel; take bytes up to the NUL
    // (or the whole array, defensively) without assuming it.
    let bytes: Vec<u8> = u
        .version
        .iter()
        .take_while(|&&c| c != 0)
        .map(|&c| c as u8)
        .collect();
    String::from_utf8_lossy(&bytes).into_owned()
}

/// Soft limit of an rlimit resource as text ("unlimited" or a number).
fn rlimit_text(resource: libc::__rlimit_resource_t) -> String {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: `r` is a valid, writable rlimit; getrlimit only writes to it.
    if unsafe { libc::getrlimit(resource, &mut r) } != 0 {
        return String::from("unknown");
    }
    if r.rlim_cur == libc::RLIM_INFINITY {
        String::from("unlimited")
    } else {
        r.rlim_cur.to_string()
    }
}

impl RealtimeConfig {
    /// Checks the values (also done when deserialising, but the fields are
    /// public, so [`Self::apply_to_current_thread`] checks again).
    pub fn validate(&self) -> Result<(), RealtimeError> {
        if !(MIN_FIFO_PRIORITY..=MAX_FIFO_PRIORITY).contains(&self.priority) {
            return Err(RealtimeError::InvalidPriority(self.priority));
        }
        if let Some(&cpu) = self.cpu_affinity.iter().find(|&&c| c >= MAX_CPUS) {
            return Err(RealtimeError::InvalidCpu(cpu));
        }
        if self.prefault_stack_bytes > MAX_PREFAULT_STACK_BYTES {
            return Err(RealtimeError::PrefaultTooLarge(self.prefault_stack_bytes));
        }
        Ok(())
    }

    /// Makes the calling thread a real-time thread: checks for PREEMPT_RT,
    /// locks memory, pins CPUs, switches to SCHED_FIFO and prefaults the stack.
    ///
    /// In `Enforce` mode the first failed step is returned as an error; in
    /// `Ignore` mode failed steps are listed in [`RealtimeReport::warnings`]
    /// and the rest still runs. An invalid configuration is an error in both
    /// modes (it is a mistake in the file, not a property of the machine).
    ///
    /// Call it on the thread that will run the loop (scheduling and affinity
    /// are per thread; `mlockall` is per process), with at least
    /// `prefault_stack_bytes` plus some margin of stack left.
    pub fn apply_to_current_thread(&self) -> Result<RealtimeReport, RealtimeError> {
        self.validate()?;
        let mut report = RealtimeReport::default();

        // Kernel first: in Enforce mode nothing is changed on a kernel that
        // cannot meet the deadlines anyway.
        let kernel = detect_preempt_rt();
        report.preempt_rt = kernel.preempt_rt;
        if !kernel.preempt_rt {
            self.fail(
                &mut report,
                RealtimeError::NotPreemptRt {
                    detail: kernel.detail,
                },
            )?;
        }

        if self.lock_memory {
            match lock_all_memory() {
                Ok(()) => report.memory_locked = true,
                Err(e) => self.fail(&mut report, e)?,
            }
        }

        // Pin before switching to FIFO so the thread migrates while it is
        // still an ordinary thread.
        if !self.cpu_affinity.is_empty() {
            match set_affinity(&self.cpu_affinity) {
                Ok(cpus) => report.affinity = cpus,
                Err(e) => self.fail(&mut report, e)?,
            }
        }

        match set_fifo(self.priority) {
            Ok(p) => report.fifo_priority = p,
            Err(e) => self.fail(&mut report, e)?,
        }

        // After mlockall, so the touched pages stay resident.
        prefault_stack(self.prefault_stack_bytes);
        Ok(report)
    }

    /// Enforce: propagate. Ignore: record the message and carry on.
    fn fail(&self, report: &mut RealtimeReport, e: RealtimeError) -> Result<(), RealtimeError> {
        match self.mode {
            RealtimeMode::Enforce => Err(e),
            RealtimeMode::Ignore => {
                report.warnings.push(e.to_string());
                Ok(())
            }
        }
    }
}

/// `mlockall(MCL_CURRENT | MCL_FUTURE)`.
fn lock_all_memory() -> Result<(), RealtimeError> {
    // SAFETY: mlockall takes flags only and touches no memory of ours.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        Ok(())
    } else {
        Err(RealtimeError::MemoryLock {
            errno: Errno::last(),
            rlimit: rlimit_text(libc::RLIMIT_MEMLOCK),
        })
    }
}

/// Pins the calling thread to `cpus` and returns the set read back.
fn set_affinity(cpus: &[usize]) -> Result<Vec<usize>, RealtimeError> {
    // SAFETY: cpu_set_t is a plain bit array; all-zero is the empty set.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    for &cpu in cpus {
        // SAFETY: `cpu < MAX_CPUS` (= CPU_SETSIZE) was checked in validate(),
        // so the bit lies inside `set`.
        unsafe { libc::CPU_SET(cpu, &mut set) };
    }
    let size = std::mem::size_of::<libc::cpu_set_t>();
    // SAFETY: pid 0 is the calling thread; `set` is a valid cpu_set_t of
    // `size` bytes that the call only reads.
    if unsafe { libc::sched_setaffinity(0, size, &set) } != 0 {
        return Err(RealtimeError::Affinity {
            cpus: cpus.to_vec(),
            errno: Errno::last(),
        });
    }
    // SAFETY: as above; the call only writes into `got`.
    let mut got: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    // SAFETY: pid 0 is the calling thread; `got` is writable and `size` long.
    if unsafe { libc::sched_getaffinity(0, size, &mut got) } != 0 {
        // Pinning worked; only the read-back failed. Report what was asked.
        let mut v = cpus.to_vec();
        v.sort_unstable();
        v.dedup();
        return Ok(v);
    }
    Ok((0..MAX_CPUS)
        // SAFETY: every index is below CPU_SETSIZE, inside `got`.
        .filter(|&c| unsafe { libc::CPU_ISSET(c, &got) })
        .collect())
}

/// Switches the calling thread to SCHED_FIFO at `priority`; returns the FIFO
/// priority read back (None if the kernel reports another policy).
fn set_fifo(priority: i32) -> Result<Option<i32>, RealtimeError> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: pthread_self() is the calling thread, alive for the call;
    // `param` is a valid sched_param the call only reads.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc != 0 {
        // pthread_* return the error number instead of setting errno.
        let errno = Errno(rc);
        let hint = if rc == libc::EPERM {
            format!(
                "RLIMIT_RTPRIO is {}; add `@realtime - rtprio {priority}` to /etc/security/limits.d/99-realtime.conf and put the user in group `realtime` (log in again), or run with CAP_SYS_NICE (in a container: --cap-add=sys_nice; with cgroup v1 also give the cgroup cpu.rt_runtime_us)",
                rlimit_text(libc::RLIMIT_RTPRIO)
            )
        } else {
            String::from("the kernel rejected the policy or priority; check realtime priority")
        };
        return Err(RealtimeError::Scheduler {
            priority,
            errno,
            hint,
        });
    }
    let mut policy = 0;
    let mut got = libc::sched_param { sched_priority: 0 };
    // SAFETY: both out-pointers are valid and writable for the call.
    let rc = unsafe { libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut got) };
    if rc != 0 {
        return Ok(Some(priority));
    }
    Ok((policy == libc::SCHED_FIFO).then_some(got.sched_priority))
}

/// Size of one recursion frame of [`prefault_stack`].
const PREFAULT_CHUNK: usize = 16 * 1024;

/// Touches about `bytes` of stack below the current frame so those pages are
/// mapped (and, after mlockall, locked) before the loop starts.
///
/// Recursion with a fixed-size array per frame, because Rust has no
/// variable-length stack arrays; `black_box` keeps the compiler from removing
/// the arrays or turning the recursion into a loop that reuses one frame.
#[inline(never)]
fn prefault_stack(bytes: usize) {
    let mut chunk = [0u8; PREFAULT_CHUNK];
    std::hint::black_box(&mut chunk);
    if bytes > PREFAULT_CHUNK {
        prefault_stack(bytes - PREFAULT_CHUNK);
    }
    std::hint::black_box(&chunk);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_libfranka_like() {
        let c = RealtimeConfig::default();
        assert_eq!(c.mode, RealtimeMode::Ignore);
        assert_eq!(c.priority, 99);
        assert!(c.lock_memory);
        assert_eq!(c.prefault_stack_bytes, 512 * 1024);
        c.validate().expect("defaults validate");
    }

    #[test]
    fn validate_rejects_bad_values() {
        let mut c = RealtimeConfig {
            priority: 0,
            ..Default::default()
        };
        assert!(matches!(
            c.validate(),
            Err(RealtimeError::InvalidPriority(0))
        ));
        c.priority = 100;
        assert!(matches!(
            c.validate(),
            Err(RealtimeError::InvalidPriority(100))
        ));
        c.priority = 50;
        c.cpu_affinity = vec![0, MAX_CPUS];
        assert!(matches!(
            c.validate(),
            Err(RealtimeError::InvalidCpu(MAX_CPUS))
        ));
        c.cpu_affinity.clear();
        c.prefault_stack_bytes = MAX_PREFAULT_STACK_BYTES + 1;
        assert!(matches!(
            c.validate(),
            Err(RealtimeError::PrefaultTooLarge(_))
        ));
    }

    #[test]
    fn errno_display_names_the_error() {
        let s = Errno(libc::EPERM).to_string();
        assert!(s.starts_with("EPERM: "), "{s}");
    }

    #[test]
    fn detect_reports_evidence() {
        let s = detect_preempt_rt();
        assert!(s.detail.contains(SYS_KERNEL_REALTIME), "{}", s.detail);
        assert!(s.detail.contains("uname version"), "{}", s.detail);
    }
}

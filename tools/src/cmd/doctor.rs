//! `robochop doctor`: is this machine ready to run RoboChop in real time?
//!
//! One line per check, each `pass`, `warn` or `fail` with the reason and,
//! where something is wrong, what to do (the steps are in
//! docs/deploying.md). Exit 0 when nothing failed, 1 otherwise. `--json`
//! prints the checks as one JSON list on the last line of stdout.
//!
//! The checks read the machine as the user running `doctor` sees it:
//! limits and capabilities apply to that user, not necessarily to the
//! service user of the systemd units (which set their own limits).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Result;
use clap::Args;
use iceoryx2::node::NodeView;
use iceoryx2::prelude::{CallbackProgression, Config, Node, NodeState};
use robochop_hil::scene::SceneSpec;
use robochop_rt::config::ControllerConfig;
use robochop_rt::rt::detect_preempt_rt;
use robochop_shared::cell::WorkCell;
use robochop_shared::ipc;
use serde::Serialize;

use crate::output::print_json;

/// Arguments of `robochop doctor`.
#[derive(Debug, Args)]
pub struct DoctorArgs {
    /// rt-controller configuration files to check (default:
    /// /etc/robochop/rt-controller.toml if it exists).
    #[arg(long = "config", value_name = "FILE")]
    configs: Vec<PathBuf>,
    /// Scene files to check.
    #[arg(long = "scene", value_name = "FILE")]
    scenes: Vec<PathBuf>,
    /// Work-cell files to check (default: /etc/robochop/cell.toml if it
    /// exists).
    #[arg(long = "cell", value_name = "FILE")]
    cells: Vec<PathBuf>,
    /// Folder searched for ONNX models (recursively).
    #[arg(long, default_value = "models")]
    models: PathBuf,
    /// Also check the robochop-bridge running on this iceoryx2 instance
    /// (default: the deployment's): that it publishes its health and its
    /// link to the other host is up.
    #[arg(long, value_name = "INSTANCE", num_args = 0..=1,
          default_missing_value = robochop_shared::services::DEFAULT_INSTANCE)]
    bridge: Option<String>,
    /// Remove the resources of dead iceoryx2 nodes (crashed processes).
    #[arg(long)]
    fix: bool,
    /// Print the checks as a JSON list on the last line of stdout.
    #[arg(long)]
    json: bool,
}

/// Outcome of one check.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// Ready.
    Pass,
    /// Works, but latency or robustness suffers; the detail says why.
    Warn,
    /// Not ready.
    Fail,
}

impl Status {
    fn word(self) -> &'static str {
        match self {
            Status::Pass => "pass",
            Status::Warn => "warn",
            Status::Fail => "fail",
        }
    }
}

/// One line of the report.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    /// Short name, e.g. `preempt-rt`.
    pub name: &'static str,
    /// The verdict.
    pub status: Status,
    /// What was found and, unless it passed, what to do.
    pub detail: String,
}

fn check(name: &'static str, status: Status, detail: impl Into<String>) -> Check {
    Check {
        name,
        status,
        detail: detail.into(),
    }
}

/// Where the deployment's controller configuration lives (the systemd
/// unit passes it to rt-controller).
pub const DEFAULT_CONTROLLER_CONFIG: &str = "/etc/robochop/rt-controller.toml";
/// Where the deployed work cell lives (deploy/ units pass it to every process).
pub const DEFAULT_CELL: &str = "/etc/robochop/cell.toml";
/// Oldest ONNX Runtime the vision host's `ort` accepts (built with `api-31`).
pub const MIN_ORT_VERSION: (u64, u64) = (1, 31);
/// /dev/shm free space below which iceoryx2 services may not fit (the
/// frame service alone takes a few tens of MiB with its subscribers).
const SHM_FAIL_BYTES: u64 = 64 << 20;
/// /dev/shm free space below which a warning is given.
const SHM_WARN_BYTES: u64 = 256 << 20;
/// Linux capability numbers (linux/capability.h).
const CAP_IPC_LOCK: u32 = 14;
const CAP_SYS_NICE: u32 = 23;

/// Run the checks.
pub fn run(args: &DoctorArgs) -> Result<ExitCode> {
    let configs: Vec<PathBuf> = if args.configs.is_empty() {
        let d = PathBuf::from(DEFAULT_CONTROLLER_CONFIG);
        if d.exists() { vec![d] } else { Vec::new() }
    } else {
        args.configs.clone()
    };
    // Settings the machine checks compare against: from the first valid
    // controller config, else the defaults the controller would use.
    let controller = configs
        .iter()
        .find_map(|p| ControllerConfig::from_file(p).ok())
        .unwrap_or_default();
    let mut checks = vec![
        preempt_rt(),
        rtprio(controller.realtime.priority),
        memlock(controller.realtime.lock_memory),
        governor(),
        isolated_cpus(&controller.realtime.cpu_affinity),
        dev_shm(),
        logind_remove_ipc(),
        stale_iceoryx2(args.fix),
        abandoned_services(args.fix),
        onnx_runtime(),
        models(&args.models),
        config_files(&configs, &args.scenes, &cell_files_to_check(&args.cells)),
        cell_files(&cell_files_to_check(&args.cells)),
        robot_address(&controller),
    ];
    if let Some(instance) = &args.bridge {
        checks.push(bridge(instance));
    }
    for c in &checks {
        eprintln!("{:<5} {:<18} {}", c.status.word(), c.name, c.detail);
    }
    let failed = checks.iter().filter(|c| c.status == Status::Fail).count();
    let warned = checks.iter().filter(|c| c.status == Status::Warn).count();
    eprintln!(
        "{} checks: {} failed, {} warnings (docs/deploying.md has the steps)",
        checks.len(),
        failed,
        warned
    );
    if args.json {
        print_json(&checks)?;
    }
    Ok(if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn preempt_rt() -> Check {
    let s = detect_preempt_rt();
    if s.preempt_rt {
        check(
            "preempt-rt",
            Status::Pass,
            format!("PREEMPT_RT kernel ({})", s.detail),
        )
    } else {
        check(
            "preempt-rt",
            Status::Fail,
            format!(
                "not a PREEMPT_RT kernel ({}): the 1 kHz loop can miss deadlines by milliseconds; install linux-image-rt-amd64 and boot it",
                s.detail
            ),
        )
    }
}

/// Soft and hard limit of a resource; `None` for unlimited.
fn rlimit(resource: libc::__rlimit_resource_t) -> Option<(Option<u64>, Option<u64>)> {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: `r` is a valid, writable rlimit; getrlimit only writes to it.
    if unsafe { libc::getrlimit(resource, &mut r) } != 0 {
        return None;
    }
    let f = |v: libc::rlim_t| (v != libc::RLIM_INFINITY).then_some(v);
    Some((f(r.rlim_cur), f(r.rlim_max)))
}

fn limit_text(v: Option<u64>) -> String {
    v.map_or_else(|| "unlimited".into(), |v| v.to_string())
}

/// True if the effective capability set holds `cap` (from /proc/self/status).
fn has_capability(cap: u32) -> bool {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("CapEff:"))
                .and_then(|h| u64::from_str_radix(h.trim(), 16).ok())
        })
        .is_some_and(|mask| mask & (1u64 << cap) != 0)
}

fn user_text() -> String {
    // SAFETY: geteuid has no preconditions and cannot fail.
    format!("uid {}", unsafe { libc::geteuid() })
}

fn rtprio(priority: i32) -> Check {
    let Some((soft, hard)) = rlimit(libc::RLIMIT_RTPRIO) else {
        return check(
            "rtprio-limit",
            Status::Fail,
            "getrlimit(RLIMIT_RTPRIO) failed",
        );
    };
    let need = priority.max(0) as u64;
    let limits = format!(
        "RLIMIT_RTPRIO soft {} hard {} for {}",
        limit_text(soft),
        limit_text(hard),
        user_text()
    );
    if soft.is_none_or(|s| s >= need) {
        check(
            "rtprio-limit",
            Status::Pass,
            format!("{limits}: SCHED_FIFO priority {priority} allowed"),
        )
    } else if has_capability(CAP_SYS_NICE) {
        check(
            "rtprio-limit",
            Status::Pass,
            format!(
                "{limits}, but this process has CAP_SYS_NICE (root), which overrides it; the rt-controller unit sets LimitRTPRIO=99 for its own user"
            ),
        )
    } else {
        check(
            "rtprio-limit",
            Status::Fail,
            format!(
                "{limits}: SCHED_FIFO priority {priority} will be refused; install deploy/99-robochop-limits.conf in /etc/security/limits.d/ and log in again (the systemd unit sets LimitRTPRIO=99 itself)"
            ),
        )
    }
}

fn memlock(lock_memory: bool) -> Check {
    let Some((soft, hard)) = rlimit(libc::RLIMIT_MEMLOCK) else {
        return check(
            "memlock-limit",
            Status::Fail,
            "getrlimit(RLIMIT_MEMLOCK) failed",
        );
    };
    let limits = format!(
        "RLIMIT_MEMLOCK soft {} hard {} for {}",
        limit_text(soft),
        limit_text(hard),
        user_text()
    );
    if soft.is_none() {
        check(
            "memlock-limit",
            Status::Pass,
            format!("{limits}: mlockall(MCL_CURRENT|MCL_FUTURE) can lock everything"),
        )
    } else if has_capability(CAP_IPC_LOCK) {
        check(
            "memlock-limit",
            Status::Pass,
            format!(
                "{limits}, but this process has CAP_IPC_LOCK (root), which overrides it; the rt-controller unit sets LimitMEMLOCK=infinity for its own user"
            ),
        )
    } else if !lock_memory {
        check(
            "memlock-limit",
            Status::Warn,
            format!(
                "{limits}; the controller config turns lock_memory off, so page faults can stall the loop"
            ),
        )
    } else {
        check(
            "memlock-limit",
            Status::Fail,
            format!(
                "{limits}: mlockall will fail or later allocations will; install deploy/99-robochop-limits.conf (memlock unlimited) and log in again"
            ),
        )
    }
}

fn governor() -> Check {
    let mut found: Vec<(String, String)> = Vec::new();
    if let Ok(rd) = std::fs::read_dir("/sys/devices/system/cpu") {
        for e in rd.filter_map(|e| e.ok()) {
            let name = e.file_name().to_string_lossy().into_owned();
            let is_cpu = name
                .strip_prefix("cpu")
                .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()));
            if !is_cpu {
                continue;
            }
            if let Ok(g) = std::fs::read_to_string(e.path().join("cpufreq/scaling_governor")) {
                found.push((name, g.trim().to_string()));
            }
        }
    }
    found.sort_by_key(|(n, _)| {
        n.trim_start_matches("cpu")
            .parse::<u32>()
            .unwrap_or(u32::MAX)
    });
    if found.is_empty() {
        return check(
            "cpu-governor",
            Status::Warn,
            "no /sys/devices/system/cpu/cpu*/cpufreq/scaling_governor: no cpufreq driver (a virtual machine, or the BIOS owns frequency scaling), so the governor cannot be checked; set the BIOS to maximum performance",
        );
    }
    let slow: Vec<String> = found
        .iter()
        .filter(|(_, g)| g != "performance")
        .map(|(c, g)| format!("{c}={g}"))
        .collect();
    if slow.is_empty() {
        check(
            "cpu-governor",
            Status::Pass,
            format!("all {} CPUs use the performance governor", found.len()),
        )
    } else {
        check(
            "cpu-governor",
            Status::Warn,
            format!(
                "{}: frequency changes add wake-up latency; set `performance` (docs/deploying.md, cpupower frequency-set -g performance)",
                slow.join(", ")
            ),
        )
    }
}

/// Parses a kernel CPU list such as `2-3,6`.
fn parse_cpu_list(s: &str) -> Option<BTreeSet<usize>> {
    let mut out = BTreeSet::new();
    for part in s.trim().split(',').filter(|p| !p.is_empty()) {
        // isolcpus= may carry flags first: `isolcpus=nohz,domain,2-3`.
        if part.chars().any(|c| c.is_ascii_alphabetic()) {
            continue;
        }
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b) = (a.parse::<usize>().ok()?, b.parse::<usize>().ok()?);
                if b < a || b - a > 4096 {
                    return None;
                }
                out.extend(a..=b);
            }
            None => {
                out.insert(part.parse().ok()?);
            }
        }
    }
    Some(out)
}

fn cmdline_param(cmdline: &str, key: &str) -> Option<String> {
    cmdline
        .split_whitespace()
        .find_map(|w| w.strip_prefix(key).and_then(|v| v.strip_prefix('=')))
        .map(str::to_string)
}

fn isolated_cpus(affinity: &[usize]) -> Check {
    let sys = std::fs::read_to_string("/sys/devices/system/cpu/isolated").ok();
    let cmdline = std::fs::read_to_string("/proc/cmdline").unwrap_or_default();
    let isolcpus = cmdline_param(&cmdline, "isolcpus");
    let nohz = cmdline_param(&cmdline, "nohz_full");
    let rcu = cmdline_param(&cmdline, "rcu_nocbs");
    let set = sys
        .as_deref()
        .and_then(parse_cpu_list)
        .filter(|s| !s.is_empty())
        .or_else(|| {
            isolcpus
                .as_deref()
                .and_then(parse_cpu_list)
                .filter(|s| !s.is_empty())
        });
    let params = format!(
        "isolcpus={} nohz_full={} rcu_nocbs={}",
        isolcpus.as_deref().unwrap_or("-"),
        nohz.as_deref().unwrap_or("-"),
        rcu.as_deref().unwrap_or("-")
    );
    let Some(set) = set else {
        return check(
            "isolated-cpus",
            Status::Warn,
            format!(
                "no isolated CPUs ({params}): the control thread shares its core with everything else; boot with isolcpus=, nohz_full= and rcu_nocbs= for the controller's core (docs/deploying.md)"
            ),
        );
    };
    let list: Vec<String> = set.iter().map(|c| c.to_string()).collect();
    let outside: Vec<String> = affinity
        .iter()
        .filter(|c| !set.contains(c))
        .map(|c| c.to_string())
        .collect();
    if !outside.is_empty() {
        return check(
            "isolated-cpus",
            Status::Warn,
            format!(
                "isolated CPUs {} ({params}), but the controller config pins to CPU {} outside them",
                list.join(","),
                outside.join(",")
            ),
        );
    }
    let mut missing = Vec::new();
    if nohz.is_none() {
        missing.push("nohz_full");
    }
    if rcu.is_none() {
        missing.push("rcu_nocbs");
    }
    if missing.is_empty() {
        check(
            "isolated-cpus",
            Status::Pass,
            format!("isolated CPUs {} ({params})", list.join(",")),
        )
    } else {
        check(
            "isolated-cpus",
            Status::Warn,
            format!(
                "isolated CPUs {} ({params}); add {} for the same CPUs so timer ticks and RCU callbacks stay off them",
                list.join(","),
                missing.join(" and ")
            ),
        )
    }
}

fn dev_shm() -> Check {
    let path = c"/dev/shm";
    // SAFETY: statvfs is plain data; zeroed is a valid value, and the call
    // only writes into it. `path` is NUL-terminated.
    let mut s: libc::statvfs = unsafe { std::mem::zeroed() };
    if unsafe { libc::statvfs(path.as_ptr(), &mut s) } != 0 {
        return check(
            "dev-shm",
            Status::Fail,
            format!(
                "statvfs(/dev/shm) failed ({}): iceoryx2 keeps its shared memory there; mount a tmpfs on /dev/shm",
                std::io::Error::last_os_error()
            ),
        );
    }
    let free = s.f_bavail as u64 * s.f_frsize as u64;
    let total = s.f_blocks as u64 * s.f_frsize as u64;
    let mib = |b: u64| b as f64 / (1u64 << 20) as f64;
    let text = format!(
        "/dev/shm: {:.0} MiB free of {:.0} MiB",
        mib(free),
        mib(total)
    );
    if free < SHM_FAIL_BYTES {
        check(
            "dev-shm",
            Status::Fail,
            format!(
                "{text}: too little for the iceoryx2 services (camera frames need tens of MiB); enlarge it (mount -o remount,size=1G /dev/shm) or clean stale files"
            ),
        )
    } else if free < SHM_WARN_BYTES {
        check(
            "dev-shm",
            Status::Warn,
            format!("{text}: enough for one system, tight for tests running beside it"),
        )
    } else {
        check("dev-shm", Status::Pass, text)
    }
}

/// `RemoveIPC=` from logind.conf and its drop-ins (the last one wins, as
/// systemd reads them: the main file, then drop-ins in name order).
fn logind_remove_ipc() -> Check {
    let mut files = vec![PathBuf::from("/etc/systemd/logind.conf")];
    for dir in [
        "/usr/lib/systemd/logind.conf.d",
        "/etc/systemd/logind.conf.d",
    ] {
        if let Ok(rd) = std::fs::read_dir(dir) {
            let mut v: Vec<PathBuf> = rd
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|e| e == "conf"))
                .collect();
            v.sort();
            files.extend(v);
        }
    }
    let mut value: Option<(String, PathBuf)> = None;
    for f in &files {
        if let Ok(text) = std::fs::read_to_string(f) {
            for line in text.lines() {
                if let Some(v) = line.trim().strip_prefix("RemoveIPC=") {
                    value = Some((v.trim().to_string(), f.clone()));
                }
            }
        }
    }
    let logind = Path::new("/usr/lib/systemd/systemd-logind").exists()
        || Path::new("/lib/systemd/systemd-logind").exists();
    match value {
        Some((v, f)) if matches!(v.as_str(), "no" | "false" | "0" | "off") => check(
            "logind-removeipc",
            Status::Pass,
            format!("RemoveIPC={v} ({})", f.display()),
        ),
        _ if !logind => check(
            "logind-removeipc",
            Status::Pass,
            "no systemd-logind on this machine: nothing removes iceoryx2's shared memory at logout",
        ),
        other => check(
            "logind-removeipc",
            Status::Warn,
            format!(
                "RemoveIPC={}: logind deletes a regular user's /dev/shm files (iceoryx2's services) when their last session ends; install deploy/logind-removeipc.conf in /etc/systemd/logind.conf.d/ (system users of the units are exempt)",
                other.map_or_else(
                    || "yes (systemd's default)".to_string(),
                    |(v, f)| format!("{v} ({})", f.display())
                )
            ),
        ),
    }
}

/// Counts iceoryx2 nodes by state; names of the dead ones.
fn list_nodes() -> Result<(usize, Vec<String>, usize), String> {
    let mut alive = 0;
    let mut dead = Vec::new();
    let mut other = 0;
    Node::<ipc::Service>::list(Config::global_config(), |state| {
        match state {
            NodeState::Alive(_) => alive += 1,
            NodeState::Dead(view) => dead.push(
                view.details()
                    .as_ref()
                    .map(|d| format!("{} (pid {})", d.name(), d.process_id().value()))
                    .unwrap_or_else(|| format!("{:?}", view.id())),
            ),
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => other += 1,
        }
        CallbackProgression::Continue
    })
    .map_err(|e| format!("{e:?}"))?;
    Ok((alive, dead, other))
}

fn stale_iceoryx2(fix: bool) -> Check {
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    let (alive, dead, other) = match list_nodes() {
        Ok(v) => v,
        Err(e) => {
            return check(
                "iceoryx2-stale",
                Status::Fail,
                format!("cannot list iceoryx2 nodes: {e}"),
            );
        }
    };
    let other_text = if other > 0 {
        format!(
            ", {other} not accessible to {} (another user's)",
            user_text()
        )
    } else {
        String::new()
    };
    if dead.is_empty() {
        return check(
            "iceoryx2-stale",
            Status::Pass,
            format!("{alive} live iceoryx2 nodes, no dead ones{other_text}"),
        );
    }
    if !fix {
        return check(
            "iceoryx2-stale",
            Status::Warn,
            format!(
                "{} dead iceoryx2 nodes left by crashed processes: {}; their services stay half-open until cleaned (each process cleans on start, or run `robochop doctor --fix`){other_text}",
                dead.len(),
                dead.join(", ")
            ),
        );
    }
    // Creating a node through the shared helper cleans every dead node up,
    // exactly as each RoboChop process does at start-up.
    let cleanup = ipc::node("robochop-doctor").map(drop);
    let after = list_nodes().map(|(_, d, _)| d.len()).unwrap_or(dead.len());
    match cleanup {
        Ok(()) if after == 0 => check(
            "iceoryx2-stale",
            Status::Pass,
            format!(
                "removed the resources of {} dead iceoryx2 nodes{other_text}",
                dead.len()
            ),
        ),
        Ok(()) => check(
            "iceoryx2-stale",
            Status::Fail,
            format!(
                "cleaned {} of {} dead iceoryx2 nodes; the rest belong to another user (run as that user or root){other_text}",
                dead.len().saturating_sub(after),
                dead.len()
            ),
        ),
        Err(e) => check(
            "iceoryx2-stale",
            Status::Fail,
            format!(
                "could not clean the {} dead iceoryx2 nodes: {e}",
                dead.len()
            ),
        ),
    }
}

/// Services a process killed while creating them left half-made (see
/// `robochop_shared::ipc::abandoned`). Each RoboChop process repairs the
/// ones it opens; this lists them all, and `--fix` removes them.
fn abandoned_services(fix: bool) -> Check {
    const NAME: &str = "iceoryx2-abandoned";
    let layout = ipc::abandoned::Layout::global();
    let found = match ipc::abandoned::find(&layout) {
        Ok(found) => found,
        Err(e) => {
            return check(
                NAME,
                Status::Fail,
                format!("cannot read {}: {e}", layout.services_dir.display()),
            );
        }
    };
    if found.is_empty() {
        return check(NAME, Status::Pass, "no half-created iceoryx2 services");
    }
    let names: Vec<&str> = found.iter().map(|a| a.service_name.as_str()).collect();
    if !fix {
        return check(
            NAME,
            Status::Warn,
            format!(
                "{} services left half-created by killed processes: {}; the processes that open them repair them (or run `robochop doctor --fix`)",
                found.len(),
                names.join(", ")
            ),
        );
    }
    let failed: Vec<String> = found
        .iter()
        .filter_map(|a| {
            ipc::abandoned::remove(a)
                .err()
                .map(|e| format!("{} ({e})", a.path.display()))
        })
        .collect();
    if failed.is_empty() {
        check(
            NAME,
            Status::Pass,
            format!(
                "removed {} half-created services: {}",
                found.len(),
                names.join(", ")
            ),
        )
    } else {
        check(
            NAME,
            Status::Fail,
            format!("could not remove {}", failed.join(", ")),
        )
    }
}

/// The ONNX Runtime version of a `libonnxruntime.so.X.Y.Z`, else of the
/// Python package it sits in (`onnxruntime/__init__.py`'s `__version__`,
/// or the `onnxruntime-X.Y.Z.dist-info` folder beside it).
pub fn ort_version(lib: &Path) -> Option<String> {
    let name = lib.file_name()?.to_string_lossy().into_owned();
    if let Some(v) = name.split(".so.").nth(1).filter(|v| v.contains('.')) {
        return Some(v.to_string());
    }
    let package = lib.parent()?.parent()?;
    if let Ok(text) = std::fs::read_to_string(package.join("__init__.py")) {
        let v = text.lines().find_map(|l| {
            let rest = l.trim().strip_prefix("__version__")?.trim_start();
            let rest = rest.strip_prefix('=')?.trim();
            Some(rest.trim_matches(|c| c == '"' || c == '\'').to_string())
        });
        if v.is_some() {
            return v;
        }
    }
    std::fs::read_dir(package.parent()?)
        .ok()?
        .filter_map(|e| e.ok())
        .find_map(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            n.strip_prefix("onnxruntime-")?
                .strip_suffix(".dist-info")
                .map(str::to_string)
        })
}

fn version_at_least(v: &str, min: (u64, u64)) -> bool {
    let mut it = v
        .split(|c: char| !c.is_ascii_digit())
        .filter_map(|s| s.parse::<u64>().ok());
    let major = it.next().unwrap_or(0);
    let minor = it.next().unwrap_or(0);
    (major, minor) >= min
}

fn onnx_runtime() -> Check {
    match robochop_vision::runtime::find_library(None) {
        Ok(path) => {
            let min = format!("{}.{}", MIN_ORT_VERSION.0, MIN_ORT_VERSION.1);
            match ort_version(&path) {
                Some(v) if version_at_least(&v, MIN_ORT_VERSION) => check(
                    "onnx-runtime",
                    Status::Pass,
                    format!("ONNX Runtime {v} at {}", path.display()),
                ),
                Some(v) => check(
                    "onnx-runtime",
                    Status::Fail,
                    format!(
                        "ONNX Runtime {v} at {} is older than {min}, which vision-host needs; run tools/scripts/setup-python or point ORT_DYLIB_PATH at a newer libonnxruntime.so",
                        path.display()
                    ),
                ),
                None => check(
                    "onnx-runtime",
                    Status::Warn,
                    format!(
                        "ONNX Runtime at {}, version unknown (no version in the file name or package); vision-host needs {min} or newer",
                        path.display()
                    ),
                ),
            }
        }
        Err(e) => check(
            "onnx-runtime",
            Status::Warn,
            format!(
                "ONNX Runtime not found ({e}); needed only where vision-host runs: run tools/scripts/setup-python or set ORT_DYLIB_PATH"
            ),
        ),
    }
}

/// Reads a protobuf varint at `*pos`.
fn varint(bytes: &[u8], pos: &mut usize) -> Option<u64> {
    let mut v = 0u64;
    for shift in (0..64).step_by(7) {
        let b = *bytes.get(*pos)?;
        *pos += 1;
        v |= u64::from(b & 0x7f) << shift;
        if b & 0x80 == 0 {
            return Some(v);
        }
    }
    None
}

/// Checks that `bytes` is a well-formed ONNX `ModelProto` at the top level:
/// every field is one of ModelProto's with its wire type, lengths end
/// exactly at the end of the file, and a graph and an opset are present.
/// Returns the IR version. (The full check, loading it, needs ONNX Runtime
/// and is the vision host's.)
pub fn check_onnx(bytes: &[u8]) -> Result<u64, String> {
    let mut pos = 0;
    let mut ir_version = None;
    let (mut graph, mut opset) = (false, false);
    while pos < bytes.len() {
        let at = pos;
        let key =
            varint(bytes, &mut pos).ok_or_else(|| format!("truncated field key at byte {at}"))?;
        let (field, wire) = (key >> 3, key & 7);
        match (field, wire) {
            (1 | 5, 0) => {
                let v = varint(bytes, &mut pos).ok_or("truncated varint")?;
                if field == 1 {
                    ir_version = Some(v);
                }
            }
            (2 | 3 | 4 | 6 | 7 | 8 | 14 | 20 | 25 | 26, 2) => {
                let len = varint(bytes, &mut pos).ok_or("truncated length")?;
                let end = usize::try_from(len)
                    .ok()
                    .and_then(|l| pos.checked_add(l))
                    .filter(|&e| e <= bytes.len())
                    .ok_or_else(|| {
                        format!("field {field} at byte {at} runs past the end of the file")
                    })?;
                graph |= field == 7;
                opset |= field == 8;
                pos = end;
            }
            _ => {
                return Err(format!(
                    "byte {at}: field {field} with wire type {wire} is not part of an ONNX model"
                ));
            }
        }
    }
    let ir = ir_version.ok_or("no ir_version")?;
    if !(1..=64).contains(&ir) {
        return Err(format!("implausible ir_version {ir}"));
    }
    if !graph {
        return Err("no graph".into());
    }
    if !opset {
        return Err("no opset_import".into());
    }
    Ok(ir)
}

fn find_onnx(dir: &Path, out: &mut Vec<PathBuf>, depth: usize) {
    if depth > 6 {
        return;
    }
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd.filter_map(|e| e.ok()) {
        let p = e.path();
        if p.is_dir() {
            find_onnx(&p, out, depth + 1);
        } else if p
            .extension()
            .is_some_and(|x| x.eq_ignore_ascii_case("onnx"))
        {
            out.push(p);
        }
    }
}

fn models(dir: &Path) -> Check {
    if !dir.is_dir() {
        return check(
            "models",
            Status::Warn,
            format!(
                "no model folder {} (run doctor from the repository root or pass --models DIR); vision-host needs its ONNX models",
                dir.display()
            ),
        );
    }
    let mut files = Vec::new();
    find_onnx(dir, &mut files, 0);
    files.sort();
    if files.is_empty() {
        return check(
            "models",
            Status::Warn,
            format!(
                "no *.onnx under {}; vision-host needs its models (tools/training)",
                dir.display()
            ),
        );
    }
    let mut good = Vec::new();
    let mut bad = Vec::new();
    for f in &files {
        let shown = f.strip_prefix(dir).unwrap_or(f).display().to_string();
        match std::fs::read(f) {
            Ok(b) if b.is_empty() => bad.push(format!("{shown}: empty")),
            // A Git LFS pointer instead of the model is a common mistake.
            Ok(b) if b.starts_with(b"version https://git-lfs") => bad.push(format!(
                "{shown}: a Git LFS pointer, not the model (git lfs pull)"
            )),
            Ok(b) => match check_onnx(&b) {
                Ok(ir) => good.push(format!("{shown} ({:.1} MB, IR {ir})", b.len() as f64 / 1e6)),
                Err(e) => bad.push(format!("{shown}: not an ONNX model ({e})")),
            },
            Err(e) => bad.push(format!("{shown}: {e}")),
        }
    }
    if bad.is_empty() {
        check(
            "models",
            Status::Pass,
            format!(
                "{} ONNX models with valid headers: {}",
                good.len(),
                good.join(", ")
            ),
        )
    } else {
        check("models", Status::Fail, bad.join("; "))
    }
}

/// The cell files given, or the deployed one if there is one.
fn cell_files_to_check(given: &[PathBuf]) -> Vec<PathBuf> {
    if given.is_empty() {
        let d = PathBuf::from(DEFAULT_CELL);
        if d.exists() { vec![d] } else { Vec::new() }
    } else {
        given.to_vec()
    }
}

/// Each cell file loads as every process loads it.
fn cell_files(cells: &[PathBuf]) -> Check {
    if cells.is_empty() {
        return check(
            "cell-file",
            Status::Pass,
            format!(
                "none given (--cell) and no {DEFAULT_CELL}: every process uses the built-in cell"
            ),
        );
    }
    let (ok, bad): (Vec<_>, Vec<_>) = cells
        .iter()
        .map(|p| WorkCell::from_file(p).map(|_| p.display().to_string()))
        .partition(Result::is_ok);
    if bad.is_empty() {
        let ok: Vec<String> = ok.into_iter().filter_map(Result::ok).collect();
        check(
            "cell-file",
            Status::Pass,
            format!("valid: {}", ok.join(", ")),
        )
    } else {
        let bad: Vec<String> = bad
            .into_iter()
            .filter_map(|r| r.err().map(|e| e.to_string()))
            .collect();
        check("cell-file", Status::Fail, bad.join("; "))
    }
}

/// The configured Franka robot answers: the command connection, the
/// handshake in the configured protocol version and a first state over
/// UDP (what a firewall would block), then the connection is closed. The
/// robot's mode is reported (a reflex needs `--recover`). Nothing moves.
fn robot_address(controller: &ControllerConfig) -> Check {
    use robochop_rt::backend::franka::session::Session;
    use robochop_rt::backend::franka::udp::StateLink;
    use robochop_rt::config::BackendConfig;
    let BackendConfig::Franka {
        address,
        protocol_version,
        ..
    } = &controller.backend
    else {
        return check(
            "robot-address",
            Status::Pass,
            "the backend is not a Franka robot (backend kind = \"franka\"): nothing to reach",
        );
    };
    let fail = |why: String| check("robot-address", Status::Fail, why);
    let Some(addr) = robochop_rt::backend::franka::parse_address(address) else {
        return fail(format!(
            "backend.address {address:?} is not an IP address or IP:port"
        ));
    };
    let Ok(version) = robochop_fci::ProtocolVersion::from_number(*protocol_version) else {
        return fail(format!(
            "backend.protocol_version {protocol_version} is not 5 to 8"
        ));
    };
    let probe = || -> Result<robochop_fci::RobotState, String> {
        let mut link = StateLink::bind(version).map_err(|e| format!("a UDP socket: {e}"))?;
        let port = link.port().map_err(|e| format!("a UDP socket: {e}"))?;
        let _session = Session::connect(
            addr,
            version,
            port,
            robochop_rt::backend::franka::CONNECT_TIMEOUT,
        )
        .map_err(|e| e.to_string())?;
        link.first_state(addr.ip(), std::time::Duration::from_secs(1))
            .map_err(|e| format!("receiving its state: {e}"))?
            .ok_or_else(|| {
                format!("the robot at {addr} took the connection but sent no state within 1 s over UDP: a firewall on this PC?")
            })
    };
    match probe() {
        Ok(state) => {
            let mode = state.robot_mode;
            let status = match mode {
                robochop_fci::RobotMode::Idle => Status::Pass,
                _ => Status::Warn,
            };
            let advice = match mode {
                robochop_fci::RobotMode::Idle => "",
                robochop_fci::RobotMode::Reflex => {
                    "; it is in a reflex: start rt-controller with --recover once the arm is clear"
                }
                _ => "; release the user stop, open the brakes and activate FCI in Desk",
            };
            check(
                "robot-address",
                status,
                format!(
                    "the robot at {addr} answers in FCI protocol version {} and streams its state (mode {mode:?}){advice}",
                    version.number()
                ),
            )
        }
        Err(why) => fail(why),
    }
}

/// How long the bridge check listens for the bridge's health (it
/// publishes every 250 ms).
const BRIDGE_LISTEN: std::time::Duration = std::time::Duration::from_secs(2);

/// The bridge on `instance`: its newest health message within
/// [`BRIDGE_LISTEN`].
fn bridge(instance: &str) -> Check {
    let fail = |why: String| check("bridge", Status::Fail, why);
    let listen = || -> Result<Option<robochop_shared::messages::BridgeHealth>, String> {
        let node = robochop_shared::ipc::node(&format!("robochop-doctor-{}", std::process::id()))
            .map_err(|e| e.to_string())?;
        let health = robochop_shared::ipc::bridge_health(&node, instance)
            .map_err(|e| e.to_string())?
            .subscriber_builder()
            .create()
            .map_err(|e| format!("bridge health subscriber: {e:?}"))?;
        let t0 = std::time::Instant::now();
        let mut newest = None;
        while t0.elapsed() < BRIDGE_LISTEN && newest.is_none() {
            while let Ok(Some(h)) = health.receive() {
                newest = Some(*h);
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        Ok(newest)
    };
    let h = match listen() {
        Ok(Some(h)) => h,
        Ok(None) => {
            return fail(format!(
                "no robochop-bridge publishes its health on instance {instance:?} (nothing within {} s): is it running, on this instance?",
                BRIDGE_LISTEN.as_secs()
            ));
        }
        Err(e) => return fail(format!("instance {instance:?}: {e}")),
    };
    let side = match h.side() {
        Some(robochop_shared::messages::BridgeSide::Robot) => "robot",
        Some(robochop_shared::messages::BridgeSide::Vision) => "vision",
        None => "unknown",
    };
    let counters = format!(
        "{side} side, up {:.0} s: {} out, {} in, {} duplicates, {} invalid, {} lost, {} link losses",
        h.uptime_s, h.forwarded_out, h.forwarded_in, h.duplicates, h.invalid, h.lost, h.link_losses
    );
    if !h.link_up() {
        return check(
            "bridge",
            Status::Fail,
            format!(
                "the link is down ({counters}): is the other host's bridge running, and does its --endpoint name this robot PC's address and port (a firewall)?"
            ),
        );
    }
    let status = if h.invalid > 0 {
        Status::Warn
    } else {
        Status::Pass
    };
    let advice = if h.invalid > 0 {
        "; invalid messages arrived: another program publishes on the bridge's keys, or the two ends run different versions"
    } else {
        ""
    };
    check(
        "bridge",
        status,
        format!("link up to {} peer(s) ({counters}){advice}", h.peers),
    )
}

/// The controller configs as rt-controller loads them: each checked again
/// with the first valid cell file (the board must lie in the workspace
/// box), or the built-in cell; and the scene files.
fn config_files(configs: &[PathBuf], scenes: &[PathBuf], cells: &[PathBuf]) -> Check {
    if configs.is_empty() && scenes.is_empty() {
        return check(
            "config-files",
            Status::Pass,
            format!(
                "none given (--config, --scene) and no {DEFAULT_CONTROLLER_CONFIG}: rt-controller runs with its built-in defaults"
            ),
        );
    }
    let cell = cells
        .iter()
        .find_map(|p| WorkCell::from_file(p).ok())
        .unwrap_or_default();
    let load = |p: &PathBuf| {
        ControllerConfig::from_file(p).and_then(|mut c| {
            c.cell = cell;
            c.validate(&p.display().to_string()).map(|()| c)
        })
    };
    let mut ok = Vec::new();
    let mut bad = Vec::new();
    for p in configs {
        match load(p) {
            Ok(_) => ok.push(format!("{} (rt-controller)", p.display())),
            Err(e) => bad.push(format!("rt-controller config {e}")),
        }
    }
    for p in scenes {
        match SceneSpec::from_file(p) {
            Ok(_) => ok.push(format!("{} (scene)", p.display())),
            Err(e) => bad.push(format!("scene {e}")),
        }
    }
    if bad.is_empty() {
        check(
            "config-files",
            Status::Pass,
            format!("valid: {}", ok.join(", ")),
        )
    } else {
        check("config-files", Status::Fail, bad.join("; "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_lists() {
        let s = |v: &[usize]| v.iter().copied().collect::<BTreeSet<_>>();
        assert_eq!(parse_cpu_list("2-3,6\n"), Some(s(&[2, 3, 6])));
        assert_eq!(parse_cpu_list("nohz,domain,1"), Some(s(&[1])));
        assert_eq!(parse_cpu_list(""), Some(s(&[])));
        assert_eq!(parse_cpu_list("3-1"), None);
        assert_eq!(parse_cpu_list("1-"), None);
        assert_eq!(parse_cpu_list("managed_irq,1-2"), Some(s(&[1, 2])));
        assert_eq!(
            cmdline_param("BOOT_IMAGE=/v ro isolcpus=2,3 quiet", "isolcpus").as_deref(),
            Some("2,3")
        );
        assert_eq!(cmdline_param("isolcpusx=1", "isolcpus"), None);
    }

    /// A minimal ModelProto: ir_version 9, producer "t", graph {}, opset {}.
    fn tiny_model() -> Vec<u8> {
        vec![
            0x08, 0x09, 0x12, 0x01, b't', 0x3a, 0x00, 0x42, 0x02, 0x10, 0x11,
        ]
    }

    #[test]
    fn onnx_headers() {
        assert_eq!(check_onnx(&tiny_model()), Ok(9));
        assert!(check_onnx(b"\x89PNG\r\n\x1a\n").is_err());
        assert!(check_onnx(b"version https://git-lfs.github.com/spec/v1").is_err());
        let mut truncated = tiny_model();
        truncated.truncate(8);
        assert!(check_onnx(&truncated).is_err());
        // No graph.
        assert!(check_onnx(&[0x08, 0x09, 0x42, 0x00]).is_err());
    }

    #[test]
    fn ort_versions() {
        assert_eq!(
            ort_version(Path::new("/x/onnxruntime/capi/libonnxruntime.so.1.31.1")).as_deref(),
            Some("1.31.1")
        );
        assert!(version_at_least("1.31.1", (1, 31)));
        assert!(version_at_least("2.0", (1, 31)));
        assert!(!version_at_least("1.22.0", (1, 31)));
    }
}

//! `robochop bench soak`: the demo task (three processes over iceoryx2, real
//! time) repeated for a wall-clock duration, optionally with the CPU and
//! memory load beside it. Reports per run: success by the plant's truth,
//! the controller's cycles, overruns and wake-up latency tails; and memory:
//! this process's resident size over the whole soak (it is the one that
//! lives throughout) and each child's peak per run (growth from run to run
//! would be a leak that a longer run makes worse).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use robochop_rt::rt::LoadGenerator;
use robochop_vision::config::resolve_path;
use serde::Serialize;

use super::demo::{DEFAULT_PROMPT, DEFAULT_SCENE};
use super::run_task;
use crate::demo_processes::{self, Binaries, DemoRun};
use crate::output::{bench_dir, write_json};
use crate::plots::{Panel, Series, write_png};

/// What `bench soak` is asked to do.
#[derive(Debug, Clone)]
pub struct SoakOptions {
    /// Wall-clock duration, s: no new run starts after it.
    pub duration_s: f64,
    /// Run the load generator beside the processes.
    pub load: bool,
    /// Folder for the runs, the JSON and the plot.
    pub out: Option<PathBuf>,
}

/// One run of the demo task.
#[derive(Debug, Clone, Serialize)]
pub struct SoakRun {
    /// Run number, from 1.
    pub run: usize,
    /// Seconds since the soak started, at the run's start.
    pub started_s: f64,
    /// Wall time of the run, s.
    pub wall_s: f64,
    /// Every goal reached by the plant's truth.
    pub success: bool,
    /// Why not, when the run ended with an error.
    pub error: Option<String>,
    /// Control cycles (from rt-controller's summary; 0 if it left none).
    pub cycles: u64,
    /// Deadlines missed.
    pub overruns: u64,
    /// Wake-up latency p99, us.
    pub wakeup_p99_us: f64,
    /// Wake-up latency p99.9, us.
    pub wakeup_p999_us: f64,
    /// Largest wake-up latency (clamped to 10 ms by the histogram), us.
    pub wakeup_max_us: f64,
    /// Peak resident size per child seen during the run, KiB.
    pub peak_rss_kib: ChildPeaks,
}

/// Peak resident size of each child program during one run, KiB (0: not
/// seen).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct ChildPeaks {
    /// plant-sim.
    pub plant_sim: u64,
    /// vision-host.
    pub vision_host: u64,
    /// rt-controller.
    pub rt_controller: u64,
}

/// What `bench soak` writes.
#[derive(Debug, Clone, Serialize)]
pub struct SoakReport {
    /// Requested duration, s.
    pub duration_s: f64,
    /// Wall time taken (the last run may end after the duration), s.
    pub wall_s: f64,
    /// The load generator ran beside it.
    pub load: bool,
    /// Load threads.
    pub load_threads: usize,
    /// The prompt and scene of every run.
    pub prompt: String,
    /// Scene file.
    pub scene: String,
    /// Runs started.
    pub runs: usize,
    /// Runs that reached every goal.
    pub successes: usize,
    /// Control cycles over all runs.
    pub cycles: u64,
    /// Deadlines missed over all runs.
    pub overruns: u64,
    /// Worst wake-up p99.9 of any run, us.
    pub worst_wakeup_p999_us: f64,
    /// Worst wake-up of any run, us.
    pub worst_wakeup_max_us: f64,
    /// This process's resident size at the end of the first run (once the
    /// models and buffers are loaded), at the end of the last, and its
    /// peak, KiB.
    pub own_rss_kib: [u64; 3],
    /// Each child's peak in the first and in the last run, KiB.
    pub child_peak_first_last_kib: [ChildPeaks; 2],
    /// Every run.
    pub per_run: Vec<SoakRun>,
}

/// Resident size of process `pid` (VmRSS), KiB.
fn rss_kib(pid: &str) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
}

/// The direct children of this process, as (program name, VmRSS KiB).
fn children_rss() -> Vec<(String, u64)> {
    let me = std::process::id().to_string();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .filter_map(Result::ok)
        .filter_map(|e| {
            let pid = e.file_name().into_string().ok()?;
            pid.bytes().all(|b| b.is_ascii_digit()).then_some(pid)
        })
        .filter_map(|pid| {
            let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
            // comm is in parentheses and may hold spaces: split after it.
            let (head, tail) = stat.rsplit_once(')')?;
            let comm = head.split_once('(')?.1.to_owned();
            let ppid = tail.split_whitespace().nth(1)?;
            (ppid == me).then(|| rss_kib(&pid).map(|r| (comm, r)))?
        })
        .collect()
}

/// The children's peaks during a run, and this process's `(s, KiB)`
/// samples.
type Samples = (ChildPeaks, Vec<(f64, u64)>);

/// Samples memory twice a second while a run is going.
struct Sampler {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<Samples>>,
}

impl Sampler {
    fn start(t0: Instant) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            let mut peaks = ChildPeaks::default();
            let mut own = Vec::new();
            let me = std::process::id().to_string();
            while !flag.load(Ordering::Relaxed) {
                for (comm, kib) in children_rss() {
                    // /proc's comm is cut at 15 characters.
                    let slot = match comm.as_str() {
                        "plant-sim" => &mut peaks.plant_sim,
                        "vision-host" => &mut peaks.vision_host,
                        "rt-controller" => &mut peaks.rt_controller,
                        _ => continue,
                    };
                    *slot = (*slot).max(kib);
                }
                if let Some(kib) = rss_kib(&me) {
                    own.push((t0.elapsed().as_secs_f64(), kib));
                }
                std::thread::sleep(Duration::from_millis(500));
            }
            (peaks, own)
        });
        Self {
            stop,
            thread: Some(thread),
        }
    }

    fn finish(mut self) -> Samples {
        self.stop.store(true, Ordering::Relaxed);
        self.thread
            .take()
            .and_then(|t| t.join().ok())
            .unwrap_or_default()
    }
}

/// The controller's figures from a run folder's `controller_summary.json`.
fn controller_figures(dir: &Path) -> (u64, u64, f64, f64, f64) {
    let v: serde_json::Value = std::fs::read_to_string(dir.join("controller_summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default();
    let c = &v["controller"];
    let w = &c["latency"]["wakeup"];
    (
        c["cycles"].as_u64().unwrap_or(0),
        c["overruns"].as_u64().unwrap_or(0),
        w["p99_us"].as_f64().unwrap_or(0.0),
        w["p999_us"].as_f64().unwrap_or(0.0),
        w["max_us"].as_f64().unwrap_or(0.0),
    )
}

/// Runs the soak, writing `soak.json` and `soak.png` under the output
/// folder. Ctrl-C or SIGTERM stops the run in progress cleanly and ends the
/// soak with what it has.
pub fn run(options: &SoakOptions) -> Result<(SoakReport, PathBuf)> {
    let binaries = Binaries::find(false)?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop))
            .context("installing a signal handler")?;
    }
    let scene_path = resolve_path(Path::new(DEFAULT_SCENE));
    let goals = run_task::goals_of(DEFAULT_PROMPT)?;
    let vision = run_task::vision_config(None)?;
    let dir = match &options.out {
        Some(d) => d.clone(),
        None => bench_dir()?.join("soak"),
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    let load_threads = if options.load { cores } else { 0 };
    let _load = if options.load {
        Some(LoadGenerator::start(load_threads, 256 * 1024 * 1024).context("starting the load")?)
    } else {
        None
    };
    let t0 = Instant::now();
    let mut per_run = Vec::new();
    let mut own: Vec<(f64, u64)> = Vec::new();
    let mut own_after_first = 0;
    while t0.elapsed().as_secs_f64() < options.duration_s && !stop.load(Ordering::Relaxed) {
        let n = per_run.len() + 1;
        let run_dir = dir.join(format!("run-{n:03}"));
        std::fs::create_dir_all(&run_dir)
            .with_context(|| format!("creating {}", run_dir.display()))?;
        let started_s = t0.elapsed().as_secs_f64();
        let sampler = Sampler::start(t0);
        let outcome = demo_processes::run(
            &binaries,
            &DemoRun {
                prompt: DEFAULT_PROMPT,
                goals: goals.clone(),
                scene: &scene_path,
                seed: n as u64,
                vision_config: None,
                cell: None,
                fci: None,
                bridge: false,
                projector: vision.projector(),
                dir: &run_dir,
            },
        );
        let (peaks, samples) = sampler.finish();
        own.extend(samples);
        if n == 1 {
            own_after_first = own.last().map_or(0, |s| s.1);
        }
        let (cycles, overruns, p99, p999, max) = controller_figures(&run_dir);
        let (success, error) = match outcome {
            Ok(o) => (o.success, o.error.clone()),
            Err(e) => (false, Some(format!("{e:#}"))),
        };
        let r = SoakRun {
            run: n,
            started_s,
            wall_s: t0.elapsed().as_secs_f64() - started_s,
            success,
            error,
            cycles,
            overruns,
            wakeup_p99_us: p99,
            wakeup_p999_us: p999,
            wakeup_max_us: max,
            peak_rss_kib: peaks,
        };
        eprintln!(
            "soak run {n} at {:.0} s: {} in {:.0} s, {} cycles, {} overruns, wake-up p99.9 {:.0} us, \
             peaks plant-sim {} / vision-host {} / rt-controller {} KiB, robochop {} KiB",
            r.started_s,
            if r.success { "success" } else { "FAILED" },
            r.wall_s,
            r.cycles,
            r.overruns,
            r.wakeup_p999_us,
            peaks.plant_sim,
            peaks.vision_host,
            peaks.rt_controller,
            own.last().map_or(0, |s| s.1)
        );
        per_run.push(r);
    }
    let own_peak = own.iter().map(|s| s.1).max().unwrap_or(0);
    let report = SoakReport {
        duration_s: options.duration_s,
        wall_s: t0.elapsed().as_secs_f64(),
        load: options.load,
        load_threads,
        prompt: DEFAULT_PROMPT.to_owned(),
        scene: DEFAULT_SCENE.to_owned(),
        runs: per_run.len(),
        successes: per_run.iter().filter(|r| r.success).count(),
        cycles: per_run.iter().map(|r| r.cycles).sum(),
        overruns: per_run.iter().map(|r| r.overruns).sum(),
        worst_wakeup_p999_us: per_run.iter().map(|r| r.wakeup_p999_us).fold(0.0, f64::max),
        worst_wakeup_max_us: per_run.iter().map(|r| r.wakeup_max_us).fold(0.0, f64::max),
        own_rss_kib: [own_after_first, own.last().map_or(0, |s| s.1), own_peak],
        child_peak_first_last_kib: [
            per_run.first().map(|r| r.peak_rss_kib).unwrap_or_default(),
            per_run.last().map(|r| r.peak_rss_kib).unwrap_or_default(),
        ],
        per_run,
    };
    write_json(&dir.join("soak.json"), &report)?;
    write_png(
        &dir.join("soak.png"),
        &title(&report),
        &panels(&report, &own),
        1000,
    )?;
    Ok((report, dir))
}

fn title(r: &SoakReport) -> String {
    format!(
        "robochop bench soak: {} runs in {:.0} s, {} successful, {} overruns in {} cycles{}",
        r.runs,
        r.wall_s,
        r.successes,
        r.overruns,
        r.cycles,
        if r.load { ", load beside it" } else { "" }
    )
}

fn panels(r: &SoakReport, own: &[(f64, u64)]) -> Vec<Panel> {
    let per_run = |f: &dyn Fn(&SoakRun) -> f64| -> Vec<(f64, f64)> {
        r.per_run.iter().map(|x| (x.run as f64, f(x))).collect()
    };
    let mib = |kib: u64| kib as f64 / 1024.0;
    vec![
        Panel::Lines {
            title: "controller per run".into(),
            x_label: "run".into(),
            y_label: "overruns / wake-up us".into(),
            log_x: false,
            series: vec![
                Series {
                    name: "overruns".into(),
                    points: per_run(&|x| x.overruns as f64),
                },
                Series {
                    name: "wake-up p99.9, us".into(),
                    points: per_run(&|x| x.wakeup_p999_us),
                },
            ],
        },
        Panel::Lines {
            title: "peak resident size per run".into(),
            x_label: "run".into(),
            y_label: "MiB".into(),
            log_x: false,
            series: vec![
                Series {
                    name: "plant-sim".into(),
                    points: per_run(&|x| mib(x.peak_rss_kib.plant_sim)),
                },
                Series {
                    name: "vision-host".into(),
                    points: per_run(&|x| mib(x.peak_rss_kib.vision_host)),
                },
                Series {
                    name: "rt-controller".into(),
                    points: per_run(&|x| mib(x.peak_rss_kib.rt_controller)),
                },
            ],
        },
        Panel::Lines {
            title: "robochop (the soak's own process) resident size".into(),
            x_label: "s".into(),
            y_label: "MiB".into(),
            log_x: false,
            series: vec![Series {
                name: "robochop".into(),
                points: own.iter().map(|&(t, k)| (t, mib(k))).collect(),
            }],
        },
    ]
}

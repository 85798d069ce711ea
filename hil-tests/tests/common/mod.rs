//! Helpers for tests that run the real processes.

#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};

/// Path of a workspace binary next to this test's executable, built first
/// if it is not there yet (`cargo test -p robochop-rt` alone does not build
/// the plant's binary).
pub fn binary(package: &str, name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> -> target/<profile>/<name>
    let dir = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("target profile folder")
        .to_path_buf();
    let path = dir.join(name);
    if !path.exists() {
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let release = dir.file_name().is_some_and(|n| n == "release");
        let mut cmd = Command::new(cargo);
        cmd.args(["build", "-q", "-p", package, "--bin", name]);
        if release {
            cmd.arg("--release");
        }
        let status = cmd.status().expect("cargo runs");
        assert!(status.success(), "building {name}");
    }
    path
}

/// A child process killed and reaped when dropped.
pub struct Process(pub Child);

impl Process {
    /// Start `path` with `args`, stderr kept for diagnostics in `log`.
    pub fn start(path: &PathBuf, args: &[&str], log: &str) -> Process {
        let err = std::fs::File::create(log).expect("log file");
        let child = Command::new(path)
            .args(args)
            .stdout(Stdio::piped())
            .stderr(err)
            .spawn()
            .unwrap_or_else(|e| panic!("{} starts: {e}", path.display()));
        Process(child)
    }

    /// Send a signal.
    pub fn signal(&self, sig: i32) {
        // SAFETY: kill(2) on our own child's pid with a valid signal number.
        unsafe {
            libc::kill(self.0.id() as i32, sig);
        }
    }

    /// Wait for exit with a timeout; `None` if still running.
    pub fn wait_timeout(
        &mut self,
        timeout: std::time::Duration,
    ) -> Option<std::process::ExitStatus> {
        let t = std::time::Instant::now();
        while t.elapsed() < timeout {
            if let Ok(Some(s)) = self.0.try_wait() {
                return Some(s);
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        None
    }
}

impl Drop for Process {
    /// SIGTERM first, so the process releases its iceoryx2 resources; SIGKILL
    /// only if it has not ended within a second.
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            self.signal(libc::SIGTERM);
            if self
                .wait_timeout(std::time::Duration::from_secs(1))
                .is_none()
            {
                let _ = self.0.kill();
            }
        }
        let _ = self.0.wait();
    }
}

/// An instance name no other test or run uses.
pub fn unique_instance(test: &str) -> String {
    format!("t{}-{test}", std::process::id())
}

/// A free TCP port on `ip`, for a bridge's endpoint: taken from the system
/// and released at once, so concurrent tests each get their own. Bridges
/// use 127.0.0.3 (`robochop_bridge::link::ONE_MACHINE_ADDRESS`); their
/// connections come from 127.0.0.1, so they never meet their own socket.
pub fn free_address_on(ip: [u8; 4]) -> std::net::SocketAddr {
    let listener =
        std::net::TcpListener::bind((std::net::Ipv4Addr::from(ip), 0)).expect("a free port");
    listener.local_addr().expect("its address")
}

/// A publisher on the plant-control service of `instance` (fault
/// injection, frame requests).
pub fn plant_control(
    node: &iceoryx2::prelude::Node<robochop_shared::ipc::Service>,
    instance: &str,
) -> iceoryx2::port::publisher::Publisher<
    robochop_shared::ipc::Service,
    robochop_shared::messages::PlantControl,
    (),
> {
    robochop_shared::ipc::plant_control(node, instance)
        .expect("plant control service")
        .publisher_builder()
        .create()
        .expect("plant control publisher")
}

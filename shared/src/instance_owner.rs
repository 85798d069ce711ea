//! One owner per role on an instance: one robot (plant-sim, or whatever
//! publishes robot state), one controller, one vision host.
//!
//! iceoryx2 lets several publishers share a service, so two plant-sims on
//! one instance would both publish robot state and the controller would
//! follow whichever it read last; two controllers would both command the
//! arm. Each binary therefore claims its role before it opens a service:
//! an exclusive advisory lock (`flock`) on `robochop/<instance>/<role>.lock`
//! in the temporary directory, holding the owner's pid and program.
//!
//! The kernel drops the lock when the owner's process ends, however it
//! ends, so a stale owner (a crashed or killed process) never blocks the
//! next one, and no file needs deleting.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::PathBuf;
use std::string::{String, ToString};

/// A role on an instance that only one process may hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The robot side: publishes robot state, takes torque commands.
    Robot,
    /// The controller: commands the robot.
    Controller,
    /// The vision host: publishes detections.
    Vision,
    /// The Zenoh bridge to the other host: publishes what crosses.
    Bridge,
}

impl Role {
    /// Lower-case name, as in the lock file's name and in messages.
    pub const fn name(self) -> &'static str {
        match self {
            Role::Robot => "robot",
            Role::Controller => "controller",
            Role::Vision => "vision",
            Role::Bridge => "bridge",
        }
    }
}

/// Why a role could not be claimed.
#[derive(Debug, thiserror::Error)]
pub enum OwnerError {
    /// Another live process holds the role.
    #[error(
        "instance '{instance}' already has a {role}: {owner}. Stop it first, or use another --instance"
    )]
    Taken {
        /// The instance.
        instance: String,
        /// The role's name.
        role: &'static str,
        /// Who holds it, as its lock file says (`plant-sim, pid 1234`).
        owner: String,
    },
    /// The instance name is not one `services::valid_instance` accepts (it
    /// becomes a folder name, so `..` or `/` must not get through).
    #[error("instance {instance:?}: {source}")]
    BadInstance {
        /// The name given.
        instance: String,
        /// The rule it breaks.
        source: crate::services::ServiceNameError,
    },
    /// The lock file could not be created or locked.
    #[error("cannot claim the {role} of instance '{instance}' ({path}): {source}")]
    Io {
        /// The instance.
        instance: String,
        /// The role's name.
        role: &'static str,
        /// The lock file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
}

/// The held role; dropping it releases it and removes the lock file (a
/// process that dies leaves the file, unlocked, for the next owner).
#[derive(Debug)]
pub struct InstanceOwner {
    _file: File,
    path: PathBuf,
}

impl InstanceOwner {
    /// The lock file.
    pub fn path(&self) -> &std::path::Path {
        &self.path
    }
}

impl Drop for InstanceOwner {
    /// Removed while still locked; a claimant that opened the old file
    /// meanwhile sees it is no longer at the path and starts again (see
    /// [`claim`]). The instance's folder goes with its last lock file.
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
        if let Some(dir) = self.path.parent() {
            let _ = std::fs::remove_dir(dir);
        }
    }
}

/// The lock file of `role` on `instance`.
pub fn lock_path(instance: &str, role: Role) -> PathBuf {
    std::env::temp_dir()
        .join("robochop")
        .join(instance)
        .join(std::format!("{}.lock", role.name()))
}

/// How often a claim starts again when an owner removed the file under it.
const CLAIM_TRIES: usize = 20;

/// Claims `role` on `instance` for this process, named `program` in the
/// message another claimant gets.
pub fn claim(instance: &str, role: Role, program: &str) -> Result<InstanceOwner, OwnerError> {
    if !crate::services::valid_instance(instance) {
        return Err(OwnerError::BadInstance {
            instance: instance.into(),
            source: crate::services::ServiceNameError::BadInstance,
        });
    }
    let path = lock_path(instance, role);
    let io = |source: std::io::Error| OwnerError::Io {
        instance: instance.into(),
        role: role.name(),
        path: path.display().to_string(),
        source,
    };
    for _ in 0..CLAIM_TRIES {
        match try_claim(&path) {
            Ok(Some(mut file)) => {
                let record = std::format!("{program}, pid {}", std::process::id());
                file.set_len(0)
                    .and_then(|()| file.seek(SeekFrom::Start(0)))
                    .and_then(|_| file.write_all(record.as_bytes()))
                    .and_then(|()| file.flush())
                    .map_err(io)?;
                return Ok(InstanceOwner { _file: file, path });
            }
            Ok(None) => continue,
            Err(Claim::Taken(owner)) => {
                return Err(OwnerError::Taken {
                    instance: instance.into(),
                    role: role.name(),
                    owner,
                });
            }
            Err(Claim::Io(e)) => return Err(io(e)),
        }
    }
    Err(io(std::io::Error::other(
        "the lock file kept being replaced while claiming it",
    )))
}

/// Why one try at a claim failed.
enum Claim {
    Taken(String),
    Io(std::io::Error),
}

/// One try: the locked file, or `None` when the file at `path` is no
/// longer the one locked (its owner removed it meanwhile: try again).
fn try_claim(path: &std::path::Path) -> Result<Option<File>, Claim> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(Claim::Io)?;
    }
    // Not truncated on open: the owner's record must survive a failed claim.
    let opened = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(path);
    let mut file = match opened {
        Ok(f) => f,
        // The folder went with the last owner's file between the two calls.
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(Claim::Io(e)),
    };
    match file.try_lock() {
        Ok(()) => {}
        Err(TryLockError::WouldBlock) => {
            let mut owner = String::new();
            let _ = file.read_to_string(&mut owner);
            let owner = owner.trim();
            return Err(Claim::Taken(if owner.is_empty() {
                "a process that has not said who it is yet".into()
            } else {
                owner.into()
            }));
        }
        Err(TryLockError::Error(e)) => return Err(Claim::Io(e)),
    }
    Ok(same_file(&file, path).then_some(file))
}

/// True when `path` still names the file `file` has open.
fn same_file(file: &File, path: &std::path::Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), std::fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn instance(tag: &str) -> String {
        std::format!("owner-test-{tag}-{}", std::process::id())
    }

    #[test]
    fn a_second_claim_is_refused_naming_the_first() {
        let i = instance("second");
        let first = claim(&i, Role::Robot, "plant-sim").expect("first claim");
        let e = claim(&i, Role::Robot, "plant-sim").expect_err("second claim");
        let text = e.to_string();
        assert!(
            text.contains(&std::format!("plant-sim, pid {}", std::process::id())),
            "{text}"
        );
        assert!(text.contains("already has a robot"), "{text}");
        // Other roles on the same instance are free.
        let controller = claim(&i, Role::Controller, "rt-controller").expect("controller");
        drop(first);
        let again = claim(&i, Role::Robot, "plant-sim").expect("free again after the owner let go");
        drop(controller);
        let path = again.path().to_path_buf();
        drop(again);
        assert!(!path.exists(), "the lock file is removed with its owner");
        assert!(
            path.parent().is_some_and(|d| !d.exists()),
            "and the instance's folder with the last one"
        );
    }

    #[test]
    fn a_stale_file_of_a_dead_owner_is_taken_over() {
        let i = instance("removed");
        let path = lock_path(&i, Role::Vision);
        std::fs::create_dir_all(path.parent().expect("folder")).expect("folder");
        // A file nobody holds (a crashed owner's) is taken over.
        std::fs::write(&path, "vision-host, pid 1").expect("stale file");
        let owner = claim(&i, Role::Vision, "vision-host").expect("stale file taken over");
        let text = std::fs::read_to_string(owner.path()).expect("record");
        assert_eq!(
            text,
            std::format!("vision-host, pid {}", std::process::id())
        );
        drop(owner);
        remove(&i);
    }

    fn remove(instance: &str) {
        if let Some(dir) = lock_path(instance, Role::Robot).parent() {
            let _ = std::fs::remove_dir_all(dir);
        }
    }

    #[test]
    fn an_instance_that_is_not_a_plain_name_is_refused() {
        assert!(matches!(
            claim("../etc", Role::Robot, "plant-sim"),
            Err(OwnerError::BadInstance { .. })
        ));
    }

    #[test]
    fn instances_do_not_share_owners() {
        let (ia, ib) = (instance("a"), instance("b"));
        let a = claim(&ia, Role::Vision, "vision-host").expect("a");
        let b = claim(&ib, Role::Vision, "vision-host").expect("b");
        assert_ne!(a.path(), b.path());
        drop((a, b));
        remove(&ia);
        remove(&ib);
    }
}

//! Services left half-created by a process killed while creating them.
//!
//! iceoryx2 (0.10) tags a service in its creator's node directory, then
//! writes the service's static config with owner read-write permissions,
//! and makes that file read-only once the service is complete. A creator
//! killed in between leaves the file writable for good: the dead-node
//! cleanup removes the creator's tag but not the file
//! (eclipse-iceoryx/iceoryx2#1584), and every later open of the service
//! waits iceoryx2's creation timeout and fails with `HangsInCreation`, so
//! that instance could never start again. Here such a file is *abandoned*
//! when it is still writable, untouched for longer than the creation
//! timeout, and no node directory holds a tag for it: a live creator has
//! its tag in place before it writes the file.
//!
//! Written by hand because iceoryx2 has no public call for it; only the
//! file layout its public [`Config`] describes is relied on.

use std::collections::BTreeSet;
use std::fs;
use std::io;
use std::os::unix::fs::PermissionsExt;
use std::path::PathBuf;
use std::string::{String, ToString};
use std::time::{Duration, SystemTime};
use std::vec::Vec;

use iceoryx2::prelude::Config;

/// Mode bits of a static config still being written (iceoryx2's
/// `INIT_PERMISSIONS`, owner read-write); a finished one is read-only.
const BEING_WRITTEN_MODE: u32 = 0o600;

/// Where iceoryx2 keeps service configs and node tags, and how long it
/// lets a creation take.
#[derive(Debug, Clone)]
pub struct Layout {
    /// Directory of the services' static configs.
    pub services_dir: PathBuf,
    /// Directory holding one folder per node, with its service tags.
    pub nodes_dir: PathBuf,
    /// File-name prefix of every iceoryx2 file (`iox2_`).
    pub prefix: String,
    /// Suffix of a static config file (`.service`).
    pub static_config_suffix: String,
    /// Suffix of a node's service tag file (`.service_tag`).
    pub service_tag_suffix: String,
    /// How long iceoryx2 waits for a creation before calling it hung.
    pub creation_timeout: Duration,
}

impl Layout {
    /// The layout of an iceoryx2 configuration.
    pub fn of(config: &Config) -> Self {
        let global = &config.global;
        Self {
            services_dir: PathBuf::from(global.service_dir().to_string()),
            nodes_dir: PathBuf::from(global.node_dir().to_string()),
            prefix: global.prefix.to_string(),
            static_config_suffix: global.service.static_config_storage_suffix.to_string(),
            service_tag_suffix: global.node.service_tag_suffix.to_string(),
            creation_timeout: global.creation_timeout,
        }
    }

    /// The layout every RoboChop process uses (iceoryx2's global config).
    pub fn global() -> Self {
        Self::of(Config::global_config())
    }
}

/// A service's static config its dead creator never finished.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Abandoned {
    /// The service's name, e.g. `robochop/main/camera_frame`.
    pub service_name: String,
    /// The file left behind.
    pub path: PathBuf,
}

/// Every abandoned service config in `layout` (none when iceoryx2 has not
/// created its directories yet).
pub fn find(layout: &Layout) -> io::Result<Vec<Abandoned>> {
    let tags = tagged_hashes(layout)?;
    let now = SystemTime::now();
    let mut found = Vec::new();
    for entry in entries_of(&layout.services_dir)? {
        let entry = entry?;
        let name = entry.file_name();
        let Some(hash) = hash_in(
            layout,
            &name.to_string_lossy(),
            &layout.static_config_suffix,
        ) else {
            continue;
        };
        if tags.contains(&hash) {
            continue;
        }
        let Ok(metadata) = entry.metadata() else {
            continue; // removed meanwhile
        };
        let idle = metadata
            .modified()
            .ok()
            .and_then(|m| now.duration_since(m).ok())
            .unwrap_or_default();
        if metadata.permissions().mode() & 0o777 != BEING_WRITTEN_MODE
            || idle <= layout.creation_timeout
        {
            continue;
        }
        let path = entry.path();
        let Ok(text) = fs::read_to_string(&path) else {
            continue;
        };
        if let Some(service_name) = service_name_in(&text) {
            found.push(Abandoned { service_name, path });
        }
    }
    found.sort_by(|a, b| a.service_name.cmp(&b.service_name));
    Ok(found)
}

/// Removes an abandoned config, so its service can be created afresh; one
/// another process removed first counts as removed.
pub fn remove(abandoned: &Abandoned) -> io::Result<()> {
    match fs::remove_file(&abandoned.path) {
        Err(e) if e.kind() != io::ErrorKind::NotFound => Err(e),
        _ => Ok(()),
    }
}

/// Removes the abandoned config of `service_name`, if there is one. True
/// when there was.
pub fn remove_service(layout: &Layout, service_name: &str) -> io::Result<bool> {
    let mut removed = false;
    for abandoned in find(layout)? {
        if abandoned.service_name == service_name {
            remove(&abandoned)?;
            removed = true;
        }
    }
    Ok(removed)
}

/// The entries of `dir`; none when iceoryx2 has not created it yet.
fn entries_of(dir: &std::path::Path) -> io::Result<Vec<io::Result<fs::DirEntry>>> {
    match fs::read_dir(dir) {
        Ok(entries) => Ok(entries.collect()),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(Vec::new()),
        Err(e) => Err(e),
    }
}

/// The service hash in an iceoryx2 file name `<prefix><hash><suffix>`.
fn hash_in(layout: &Layout, file_name: &str, suffix: &str) -> Option<String> {
    file_name
        .strip_prefix(layout.prefix.as_str())?
        .strip_suffix(suffix)
        .map(str::to_string)
}

/// Hashes of the services some node (live, or dead and not yet cleaned up)
/// has tagged.
fn tagged_hashes(layout: &Layout) -> io::Result<BTreeSet<String>> {
    let mut hashes = BTreeSet::new();
    for node in entries_of(&layout.nodes_dir)? {
        let Ok(tags) = fs::read_dir(node?.path()) else {
            continue; // not a folder, or removed meanwhile
        };
        hashes.extend(tags.flatten().filter_map(|tag| {
            hash_in(
                layout,
                &tag.file_name().to_string_lossy(),
                &layout.service_tag_suffix,
            )
        }));
    }
    Ok(hashes)
}

/// The `service_name = "..."` line of a static config.
fn service_name_in(text: &str) -> Option<String> {
    text.lines().find_map(|line| {
        let value = line.trim().strip_prefix("service_name")?.trim_start();
        let value = value.strip_prefix('=')?.trim();
        Some(value.strip_prefix('"')?.strip_suffix('"')?.to_string())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::format;
    use std::path::Path;

    /// A folder of its own under the temporary directory.
    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("robochop-abandoned-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).expect("scratch folder");
        dir
    }

    fn layout(root: &Path) -> Layout {
        let layout = Layout {
            services_dir: root.join("services"),
            nodes_dir: root.join("nodes"),
            prefix: "iox2_".into(),
            static_config_suffix: ".service".into(),
            service_tag_suffix: ".service_tag".into(),
            creation_timeout: Duration::ZERO,
        };
        fs::create_dir_all(&layout.services_dir).expect("services folder");
        fs::create_dir_all(&layout.nodes_dir).expect("nodes folder");
        layout
    }

    fn config(layout: &Layout, hash: &str, name: &str, mode: u32) -> PathBuf {
        let path = layout.services_dir.join(format!("iox2_{hash}.service"));
        let text = format!("service_hash = \"{hash}\"\nservice_name = \"{name}\"\n");
        fs::write(&path, text).expect("config file");
        fs::set_permissions(&path, fs::Permissions::from_mode(mode)).expect("mode");
        path
    }

    #[test]
    fn only_an_unfinished_untagged_config_is_abandoned() {
        let root = scratch("find");
        let layout = layout(&root);
        let left = config(&layout, "aa11", "robochop/t/camera_frame", 0o600);
        config(&layout, "bb22", "robochop/t/robot_state", 0o400);
        config(&layout, "cc33", "robochop/t/detections", 0o600);
        let node = layout.nodes_dir.join("1234");
        fs::create_dir_all(&node).expect("node folder");
        fs::write(node.join("iox2_cc33.service_tag"), "").expect("tag");
        let found = find(&layout).expect("scan");
        assert_eq!(
            found,
            [Abandoned {
                service_name: "robochop/t/camera_frame".into(),
                path: left,
            }]
        );
        let _ = fs::remove_dir_all(&root);
    }

    #[test]
    fn a_config_younger_than_the_creation_timeout_is_left_alone() {
        let root = scratch("young");
        let mut layout = layout(&root);
        layout.creation_timeout = Duration::from_secs(3600);
        config(&layout, "aa11", "robochop/t/camera_frame", 0o600);
        assert_eq!(find(&layout).expect("scan"), []);
        let _ = fs::remove_dir_all(&root);
    }

    #[test]
    fn remove_takes_only_the_named_service() {
        let root = scratch("remove");
        let layout = layout(&root);
        let camera = config(&layout, "aa11", "robochop/t/camera_frame", 0o600);
        let state = config(&layout, "bb22", "robochop/t/robot_state", 0o600);
        assert!(remove_service(&layout, "robochop/t/camera_frame").expect("remove"));
        assert!(!camera.exists() && state.exists());
        assert!(!remove_service(&layout, "robochop/t/camera_frame").expect("again"));
        let _ = fs::remove_dir_all(&root);
    }

    #[test]
    fn missing_folders_mean_nothing_abandoned() {
        let root = scratch("missing");
        let mut layout = layout(&root);
        layout.services_dir = root.join("none");
        layout.nodes_dir = root.join("none either");
        assert_eq!(find(&layout).expect("scan"), []);
        let _ = fs::remove_dir_all(&root);
    }
}

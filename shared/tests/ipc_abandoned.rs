//! A process killed while creating a service leaves its static config
//! half-written, and iceoryx2 alone then refuses that service for good
//! (`HangsInCreation`); the project's opener removes the leftover and
//! creates the service afresh.

#![cfg(feature = "ipc")]

use std::fs;
use std::os::unix::fs::PermissionsExt;
use std::time::{Duration, SystemTime};

use iceoryx2::prelude::*;
use robochop_shared::ipc::{self, abandoned};
use robochop_shared::services;

#[test]
fn a_service_its_creator_died_creating_is_created_afresh() {
    let instance = format!("abandoned-{}", std::process::id());
    let node = ipc::node(&format!("abandoned-test-{}", std::process::id())).expect("node");
    let name = services::service_name(&instance, services::CAMERA_FRAME).expect("name");
    let layout = abandoned::Layout::global();

    // The finished config, as a creator writes it; then the service goes.
    let service = ipc::camera_frame(&node, &instance).expect("camera service");
    let file = fs::read_dir(&layout.services_dir)
        .expect("services folder")
        .flatten()
        .map(|e| e.path())
        .find(|p| {
            fs::read_to_string(p).is_ok_and(|t| t.contains(&format!("\"{}\"", name.as_str())))
        })
        .expect("the service's static config");
    let text = fs::read(&file).expect("config text");
    drop(service);
    assert!(!file.exists(), "dropping the only port removes the service");

    // What a creator killed before finishing leaves: the same file, still
    // writable, older than the creation timeout, with no node's tag.
    fs::write(&file, &text).expect("half-written config");
    fs::set_permissions(&file, fs::Permissions::from_mode(0o600)).expect("mode");
    let long_ago = SystemTime::now() - layout.creation_timeout - Duration::from_secs(1);
    fs::File::options()
        .write(true)
        .open(&file)
        .and_then(|f| f.set_modified(long_ago))
        .expect("mtime");
    let bare = node
        .service_builder(&ServiceName::new(name.as_str()).expect("service name"))
        .publish_subscribe::<[u8]>()
        .user_header::<robochop_shared::messages::FrameHeader>()
        .open_or_create();
    assert!(
        bare.is_err(),
        "iceoryx2 alone opened a half-created service; this test no longer reproduces the leftover"
    );

    let found = abandoned::find(&layout).expect("scan");
    assert!(
        found.iter().any(|a| a.service_name == name.as_str()),
        "{found:?}"
    );
    let service = ipc::camera_frame(&node, &instance).expect("the opener repairs the service");
    let publisher = service.publisher_builder().create();
    assert!(publisher.is_ok(), "the repaired service works");
    assert!(
        !abandoned::find(&layout)
            .expect("scan")
            .iter()
            .any(|a| a.service_name == name.as_str())
    );
}

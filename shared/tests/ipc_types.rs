//! A process that opens one of the project's services with another message
//! type is refused by iceoryx2 when it opens the service, so a message of
//! the wrong type never reaches a subscriber; and the project's own opener
//! says which service it could not open.

#![cfg(feature = "ipc")]

use iceoryx2::prelude::*;
use robochop_shared::ipc;
use robochop_shared::messages::{Detections, RobotState};
use robochop_shared::services;

#[test]
fn a_service_opened_with_another_message_type_is_refused() {
    let instance = format!("types-{}", std::process::id());
    let node = ipc::node(&format!("types-test-{}", std::process::id())).expect("node");
    // The real service, as the plant opens it.
    let _state = ipc::robot_state(&node, &instance).expect("robot state service");
    // Someone else's process, with the wrong payload type on the same name.
    let name = services::service_name(&instance, services::ROBOT_STATE).expect("name");
    let name = ServiceName::new(name.as_str()).expect("service name");
    let wrong = node
        .service_builder(&name)
        .publish_subscribe::<Detections>()
        .open_or_create();
    assert!(
        wrong.is_err(),
        "a Detections publisher joined the robot state service"
    );

    // The other way round: the project's opener on a service someone
    // created with a wrong type names the service in its error.
    let other = format!("{instance}-b");
    let name_b = services::service_name(&other, services::DETECTIONS).expect("name");
    let name_b = ServiceName::new(name_b.as_str()).expect("service name");
    let _foreign = node
        .service_builder(&name_b)
        .publish_subscribe::<RobotState>()
        .open_or_create()
        .expect("foreign service");
    let e = match ipc::detections(&node, &other) {
        Ok(_) => panic!("opened detections on a RobotState service"),
        Err(e) => e.to_string(),
    };
    assert!(e.contains("detections"), "{e}");
}

//! Two bridges on one machine: two iceoryx2 instances stand for the two
//! hosts, and the bridges talk Zenoh over loopback TCP on a free port.
//! Every wait is bounded. Either side may start first, and either may
//! restart.

use std::time::{Duration, Instant};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::Node;
use robochop_bridge::envelope::{Envelope, Stream};
use robochop_bridge::{BridgeConfig, BridgeThread, Endpoint};
use robochop_shared::ipc::{self, MAX_FRAME_BYTES, Service};
use robochop_shared::messages::{BridgeHealth, BridgeSide, Detections, FrameHeader, PixelFormat};
use zenoh::Wait;

const LEASE: Duration = Duration::from_millis(500);

/// Starts a bridge of `side` on `instance` on a thread of its own.
fn start(side: BridgeSide, instance: &str, endpoint: Endpoint) -> BridgeThread {
    BridgeThread::start(BridgeConfig {
        side,
        instance: instance.to_string(),
        endpoint,
        lease: LEASE,
    })
    .expect("the bridge opened")
}

fn instance(test: &str, host: &str) -> String {
    format!("t{}-{test}-{host}", std::process::id())
}

/// The robot host's test ports: a camera publishing frames, and the
/// controller's view of detections.
struct RobotHost {
    frames: Publisher<Service, [u8], FrameHeader>,
    detections: Subscriber<Service, Detections, ()>,
    health: Subscriber<Service, BridgeHealth, ()>,
    _node: Node<Service>,
}

impl RobotHost {
    fn open(instance: &str) -> Self {
        let node = ipc::node(&format!("robot-host-{instance}")).expect("node");
        let frames = ipc::camera_frame(&node, instance)
            .expect("service")
            .publisher_builder()
            .initial_max_slice_len(MAX_FRAME_BYTES)
            .create()
            .expect("frame publisher");
        let detections = ipc::detections(&node, instance)
            .expect("service")
            .subscriber_builder()
            .create()
            .expect("detections subscriber");
        let health = ipc::bridge_health(&node, instance)
            .expect("service")
            .subscriber_builder()
            .create()
            .expect("health subscriber");
        Self {
            frames,
            detections,
            health,
            _node: node,
        }
    }

    fn publish_frame(&self, header: &FrameHeader, pixels: &[u8]) {
        let mut s = self.frames.loan_slice_uninit(pixels.len()).expect("loan");
        *s.user_header_mut() = *header;
        s.write_from_slice(pixels).send().expect("send frame");
    }

    /// Waits up to 5 s for the robot side's health to be `what`.
    fn wait_for_health(&self, what: &str, is: impl Fn(&BridgeHealth) -> bool) {
        let deadline = Instant::now() + Duration::from_secs(5);
        let mut last = None;
        while Instant::now() < deadline {
            if let Some(h) = self.newest_health() {
                if is(&h) {
                    return;
                }
                last = Some(h);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        panic!("the robot side's health was not {what} within 5 s: {last:?}");
    }

    fn newest_health(&self) -> Option<BridgeHealth> {
        let mut newest = None;
        while let Ok(Some(h)) = self.health.receive() {
            newest = Some(*h);
        }
        newest
    }
}

/// The vision host's test ports: vision-host's view of frames and its
/// detections publisher.
struct VisionHost {
    frames: Subscriber<Service, [u8], FrameHeader>,
    detections: Publisher<Service, Detections, ()>,
    _node: Node<Service>,
}

impl VisionHost {
    fn open(instance: &str) -> Self {
        let node = ipc::node(&format!("vision-host-{instance}")).expect("node");
        let frames = ipc::camera_frame(&node, instance)
            .expect("service")
            .subscriber_builder()
            .create()
            .expect("frame subscriber");
        let detections = ipc::detections(&node, instance)
            .expect("service")
            .publisher_builder()
            .create()
            .expect("detections publisher");
        Self {
            frames,
            detections,
            _node: node,
        }
    }
}

fn frame(sequence: u64) -> (FrameHeader, Vec<u8>) {
    let mut h = FrameHeader::new(640, 480, PixelFormat::Rgb8);
    h.sequence = sequence;
    h.capture_time_s = 100.0 + sequence as f64 * 0.5;
    h.o_t_ee_at_capture[12] = 0.41;
    h.o_t_ee_at_capture[14] = 0.55;
    h.intrinsics_id = 3;
    let px = (0..640 * 480 * 3)
        .map(|i| ((i as u64 * 31 + sequence) % 251) as u8)
        .collect();
    (h, px)
}

fn detections(frame_sequence: u64) -> Detections {
    let mut d = Detections::new(frame_sequence, 100.0 + frame_sequence as f64 * 0.5);
    d.processing_time_s = 0.125;
    d
}

/// Publishes frames (sequence from `first`, one every 20 ms) until one
/// arrives on the vision host, within 10 s; returns what arrived.
fn frames_until_through(
    robot: &RobotHost,
    vision: &VisionHost,
    first: u64,
) -> (FrameHeader, Vec<u8>, u64) {
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut seq = first;
    loop {
        assert!(Instant::now() < deadline, "no frame crossed within 10 s");
        let (h, px) = frame(seq);
        robot.publish_frame(&h, &px);
        let sent_at = Instant::now();
        while sent_at.elapsed() < Duration::from_millis(20) {
            if let Ok(Some(s)) = vision.frames.receive() {
                return (*s.user_header(), s.payload().to_vec(), seq);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        seq += 1;
    }
}

/// Publishes detections (frame sequence from `first`) until one arrives
/// on the robot host, within 10 s; returns it.
fn detections_until_through(robot: &RobotHost, vision: &VisionHost, first: u64) -> Detections {
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut seq = first;
    loop {
        assert!(
            Instant::now() < deadline,
            "no detections crossed within 10 s"
        );
        vision
            .detections
            .send_copy(detections(seq))
            .expect("send detections");
        let sent_at = Instant::now();
        while sent_at.elapsed() < Duration::from_millis(20) {
            if let Ok(Some(d)) = robot.detections.receive() {
                return *d;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        seq += 1;
    }
}

#[test]
fn a_frame_crosses_unchanged_and_detections_come_back() {
    let (ri, vi) = (instance("roundtrip", "r"), instance("roundtrip", "v"));
    let ep = Endpoint::free_loopback().expect("a free port");
    let robot = RobotHost::open(&ri);
    let vision = VisionHost::open(&vi);
    let robot_bridge = start(BridgeSide::Robot, &ri, ep);
    let vision_bridge = start(BridgeSide::Vision, &vi, ep);

    let (header, pixels, seq) = frames_until_through(&robot, &vision, 1);
    let (sent_header, sent_pixels) = frame(header.sequence);
    assert!(header.sequence <= seq);
    assert_eq!(
        header, sent_header,
        "header identical, capture time included"
    );
    assert!(pixels == sent_pixels, "pixels identical");

    let d = detections_until_through(&robot, &vision, header.sequence);
    assert_eq!(d, detections(d.frame_sequence), "detections identical");

    let v = vision_bridge.stop().expect("the vision bridge ran");
    let r = robot_bridge.stop().expect("the robot bridge ran");
    assert!(r.forwarded_out >= 1 && v.forwarded_in >= 1, "{r:?} {v:?}");
    assert!(v.forwarded_out >= 1 && r.forwarded_in >= 1, "{r:?} {v:?}");
    assert_eq!(
        (r.invalid, v.invalid, r.duplicates, v.duplicates),
        (0, 0, 0, 0)
    );
}

#[test]
fn a_burst_arrives_in_order_with_the_newest_delivered() {
    let (ri, vi) = (instance("burst", "r"), instance("burst", "v"));
    let ep = Endpoint::free_loopback().expect("a free port");
    let robot = RobotHost::open(&ri);
    let vision = VisionHost::open(&vi);
    let _robot_bridge = start(BridgeSide::Robot, &ri, ep);
    let _vision_bridge = start(BridgeSide::Vision, &vi, ep);
    let first = detections_until_through(&robot, &vision, 1).frame_sequence;

    let burst: Vec<u64> = (first + 1000..first + 1020).collect();
    for &s in &burst {
        vision.detections.send_copy(detections(s)).expect("send");
    }
    let newest = *burst.last().expect("a burst");
    let mut got = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(5);
    while got.last() != Some(&newest) {
        assert!(
            Instant::now() < deadline,
            "the newest of the burst did not arrive: {got:?}"
        );
        while let Ok(Some(d)) = robot.detections.receive() {
            got.push(d.frame_sequence);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let in_burst: Vec<u64> = got.iter().copied().filter(|s| burst.contains(s)).collect();
    assert!(
        in_burst.windows(2).all(|w| w[0] < w[1]),
        "in order: {in_burst:?}"
    );
}

#[test]
fn junk_on_a_key_is_counted_and_never_republished() {
    let (ri, vi) = (instance("junk", "r"), instance("junk", "v"));
    let ep = Endpoint::free_loopback().expect("a free port");
    let robot = RobotHost::open(&ri);
    let vision = VisionHost::open(&vi);
    let _robot_bridge = start(BridgeSide::Robot, &ri, ep);
    let _vision_bridge = start(BridgeSide::Vision, &vi, ep);
    let good = detections_until_through(&robot, &vision, 1);

    // A third Zenoh peer, a stranger on the robot side's endpoint.
    let config = zenoh::Config::from_json5(&format!(
        r#"{{ mode: "peer", connect: {{ endpoints: ["{ep}"] }},
             scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }} }}"#
    ))
    .expect("config");
    let stranger = zenoh::open(config).wait().expect("stranger session");
    let key = Stream::Detections.key();
    let valid_payload = robochop_bridge::payload::encode_detections(&detections(7)).expect("enc");
    let envelope = |stream, boot_id, sequence| {
        Envelope {
            stream,
            boot_id,
            sequence,
        }
        .encode()
        .to_vec()
    };
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut invalid = 0;
    while invalid < 4 {
        assert!(
            Instant::now() < deadline,
            "junk was not counted: invalid {invalid}"
        );
        // No envelope; a short one; the wrong stream; a good envelope on junk.
        stranger
            .put(key, valid_payload.clone())
            .wait()
            .expect("put");
        stranger
            .put(key, valid_payload.clone())
            .attachment(vec![1u8, 2, 3])
            .wait()
            .expect("put");
        stranger
            .put(key, valid_payload.clone())
            .attachment(envelope(Stream::Frames, 9, 1))
            .wait()
            .expect("put");
        stranger
            .put(key, b"junk".to_vec())
            .attachment(envelope(Stream::Detections, 9, 1))
            .wait()
            .expect("put");
        std::thread::sleep(Duration::from_millis(100));
        if let Some(h) = robot.newest_health() {
            invalid = h.invalid;
        }
    }
    std::thread::sleep(Duration::from_millis(100));
    while let Ok(Some(d)) = robot.detections.receive() {
        assert!(
            d.frame_sequence != 7,
            "junk was republished into iceoryx2 (good detections were {})",
            good.frame_sequence
        );
    }
    drop(stranger);
}

#[test]
fn a_restarted_vision_bridge_resumes_the_flow_and_nothing_old_is_replayed() {
    let (ri, vi) = (instance("restart", "r"), instance("restart", "v"));
    let ep = Endpoint::free_loopback().expect("a free port");
    let robot = RobotHost::open(&ri);
    let vision = VisionHost::open(&vi);
    let _robot_bridge = start(BridgeSide::Robot, &ri, ep);
    let vision_bridge = start(BridgeSide::Vision, &vi, ep);
    detections_until_through(&robot, &vision, 1);
    frames_until_through(&robot, &vision, 1);
    // The link is counted every 100 ms: a link that came and went between
    // two counts would not be seen at all.
    robot.wait_for_health("link up", |h| h.link_up());

    drop(vision_bridge);
    // The robot side notices within about a lease.
    robot.wait_for_health("link down, one loss", |h| {
        !h.link_up() && h.link_losses == 1
    });
    // Frames published while the link is down go nowhere.
    for s in 5000..5010 {
        let (h, px) = frame(s);
        robot.publish_frame(&h, &px);
        std::thread::sleep(Duration::from_millis(5));
    }
    while let Ok(Some(_)) = vision.frames.receive() {}

    let _vision_bridge = start(BridgeSide::Vision, &vi, ep);
    let d = detections_until_through(&robot, &vision, 9000);
    assert!(d.frame_sequence >= 9000);
    let (h, _, _) = frames_until_through(&robot, &vision, 9000);
    assert!(
        h.sequence >= 9000,
        "a frame from the outage was replayed: {}",
        h.sequence
    );
    robot.wait_for_health("link up again", |h| h.link_up());
}

#[test]
fn the_vision_side_started_first_connects_once_the_robot_side_listens() {
    let (ri, vi) = (instance("order", "r"), instance("order", "v"));
    let ep = Endpoint::free_loopback().expect("a free port");
    let robot = RobotHost::open(&ri);
    let vision = VisionHost::open(&vi);
    // Nothing listens yet: the vision side keeps trying in the background.
    let _vision_bridge = start(BridgeSide::Vision, &vi, ep);
    std::thread::sleep(Duration::from_millis(700));
    let robot_bridge = start(BridgeSide::Robot, &ri, ep);
    robot.wait_for_health("link up", |h| h.link_up());
    detections_until_through(&robot, &vision, 1);
    frames_until_through(&robot, &vision, 1);

    // The robot side restarted: the vision side finds it again.
    drop(robot_bridge);
    std::thread::sleep(Duration::from_millis(300));
    let _robot_bridge = start(BridgeSide::Robot, &ri, ep);
    let d = detections_until_through(&robot, &vision, 500);
    assert!(d.frame_sequence >= 500, "{}", d.frame_sequence);
}

//! One host's bridge: its side's two lanes, the link and its health.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::Node;
use robochop_shared::instance_owner::{self, InstanceOwner, Role};
use robochop_shared::ipc::{self, Service};
use robochop_shared::messages::{BridgeHealth, BridgeSide};

use crate::BridgeError;
use crate::envelope::Stream;
use crate::lanes::{DetectionsIn, DetectionsOut, FramesIn, FramesOut, LinkReceiver, LinkSender};
use crate::link::{self, Endpoint, LinkConfig};

/// How long one step waits for an arrival before it looks at the
/// outgoing service again: the most a message waits in this host's
/// iceoryx2 before it is sent.
pub const POLL: Duration = Duration::from_micros(200);

/// How often the link's peers are counted.
const LINK_CHECK: Duration = Duration::from_millis(100);

/// How often [`BridgeHealth`] is published.
pub const HEALTH_PERIOD: Duration = Duration::from_millis(250);

/// What a bridge is started with.
#[derive(Debug, Clone)]
pub struct BridgeConfig {
    /// Which host this is.
    pub side: BridgeSide,
    /// This host's iceoryx2 instance.
    pub instance: String,
    /// The robot side's address (it listens, the vision side connects).
    pub endpoint: Endpoint,
    /// A peer silent this long is taken as gone.
    pub lease: Duration,
}

/// The lanes of one side.
enum Lanes {
    Robot {
        frames: FramesOut,
        detections: DetectionsIn,
    },
    Vision {
        detections: DetectionsOut,
        frames: FramesIn,
    },
}

impl Lanes {
    /// Moves what is waiting: the incoming lane waits up to `wait` for a
    /// first arrival.
    fn pump(&mut self, wait: Duration, health: &mut BridgeHealth) -> Result<(), BridgeError> {
        match self {
            Lanes::Robot { frames, detections } => {
                detections.pump(wait, health)?;
                frames.pump(health)
            }
            Lanes::Vision { detections, frames } => {
                frames.pump(wait, health)?;
                detections.pump(health)
            }
        }
    }
}

/// A link up or down, seen since the last step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkChange {
    /// A peer connected.
    Up,
    /// The last peer went.
    Down,
}

/// A running bridge; [`Bridge::step`] moves what is waiting, [`Bridge::run`]
/// steps until told to stop.
pub struct Bridge {
    lanes: Lanes,
    health: BridgeHealth,
    health_publisher: Publisher<Service, BridgeHealth, ()>,
    started: Instant,
    last_link_check: Instant,
    last_health: Instant,
    session: zenoh::Session,
    _node: Node<Service>,
    _owner: InstanceOwner,
}

impl Bridge {
    /// Claims the bridge role of the instance, opens the link and both
    /// lanes of `config.side`.
    pub fn open(config: &BridgeConfig) -> Result<Self, BridgeError> {
        let owner = instance_owner::claim(&config.instance, Role::Bridge, "robochop-bridge")?;
        let boot_id: u64 = rand::random();
        let node = ipc::node(&format!("robochop-bridge-{}", std::process::id()))?;
        let session = LinkConfig {
            side: config.side,
            endpoint: config.endpoint,
            lease: config.lease,
        }
        .open()?;
        let instance = config.instance.as_str();
        let lanes = match config.side {
            BridgeSide::Robot => Lanes::Robot {
                frames: FramesOut::open(
                    &node,
                    instance,
                    LinkSender::declare(&session, Stream::Frames, boot_id)?,
                )?,
                detections: DetectionsIn::open(
                    &node,
                    instance,
                    LinkReceiver::declare(&session, Stream::Detections)?,
                )?,
            },
            BridgeSide::Vision => Lanes::Vision {
                detections: DetectionsOut::open(
                    &node,
                    instance,
                    LinkSender::declare(&session, Stream::Detections, boot_id)?,
                )?,
                frames: FramesIn::open(
                    &node,
                    instance,
                    LinkReceiver::declare(&session, Stream::Frames)?,
                )?,
            },
        };
        let health_publisher = ipc::bridge_health(&node, instance)?
            .publisher_builder()
            .create()
            .map_err(|e| {
                BridgeError::Ipc(ipc::IpcError {
                    what: "bridge health publisher".into(),
                    detail: format!("{e:?}"),
                })
            })?;
        let now = Instant::now();
        Ok(Self {
            lanes,
            health: BridgeHealth::new(config.side, boot_id),
            health_publisher,
            started: now,
            last_link_check: now - LINK_CHECK,
            last_health: now - HEALTH_PERIOD,
            session,
            _node: node,
            _owner: owner,
        })
    }

    /// The counters so far.
    pub fn health(&self) -> BridgeHealth {
        self.health
    }

    /// Moves what is waiting (waiting up to `wait` for an arrival), counts
    /// the peers every 100 ms and publishes the health every 250 ms.
    /// Returns a change of the link, when there was one.
    pub fn step(&mut self, wait: Duration) -> Result<Option<LinkChange>, BridgeError> {
        self.lanes.pump(wait, &mut self.health)?;
        self.health.uptime_s = self.started.elapsed().as_secs_f64();
        let mut change = None;
        if self.last_link_check.elapsed() >= LINK_CHECK {
            self.last_link_check = Instant::now();
            change = self.check_link();
        }
        if self.last_health.elapsed() >= HEALTH_PERIOD || change.is_some() {
            self.last_health = Instant::now();
            // A health message nobody reads is not an error of the bridge.
            let _ = self.health_publisher.send_copy(self.health);
        }
        Ok(change)
    }

    fn check_link(&mut self) -> Option<LinkChange> {
        let peers = link::peer_count(&self.session);
        let was_up = self.health.link_up();
        self.health.peers = peers;
        self.health.link_up = u8::from(peers > 0);
        match (was_up, peers > 0) {
            (false, true) => Some(LinkChange::Up),
            (true, false) => {
                self.health.link_losses += 1;
                Some(LinkChange::Down)
            }
            _ => None,
        }
    }

    /// Steps until `stop` is set, calling `on_change` on each link change
    /// and `on_tick` about every `tick` with the counters.
    pub fn run(
        &mut self,
        stop: &AtomicBool,
        tick: Duration,
        mut on_change: impl FnMut(LinkChange, &BridgeHealth),
        mut on_tick: impl FnMut(&BridgeHealth),
    ) -> Result<(), BridgeError> {
        let mut last_tick = Instant::now();
        while !stop.load(Ordering::Relaxed) {
            if let Some(c) = self.step(POLL)? {
                on_change(c, &self.health);
            }
            if last_tick.elapsed() >= tick {
                last_tick = Instant::now();
                on_tick(&self.health);
            }
        }
        Ok(())
    }
}

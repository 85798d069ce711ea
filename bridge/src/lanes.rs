//! The four one-way lanes: frames and detections, each out of this host's
//! iceoryx2 onto the link, or off the link into it. The robot side runs
//! frames out and detections in, the vision side the other two.
//!
//! Quality of service, because a frame is 1 MB and detections 20 KB that
//! the arm waits for: frames go at a low priority and are dropped under
//! congestion; detections go express (not batched) at the highest
//! priority, so they never queue behind a frame. Receivers keep only the
//! newest few messages ([`FRAMES_KEPT`], [`DETECTIONS_KEPT`]): after a
//! stall nothing old is replayed, and what was shed shows as lost
//! sequence numbers.

use std::time::Duration;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use robochop_shared::ipc::{self, MAX_FRAME_BYTES, Service};
use robochop_shared::messages::{BridgeHealth, Detections, FrameHeader};
use zenoh::Wait;
use zenoh::handlers::{RingChannel, RingChannelHandler};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::Sample;

use crate::BridgeError;
use crate::envelope::{Envelope, EnvelopeError, Stream};
use crate::payload::{self, PayloadError};
use crate::sequence::{SequenceFilter, Verdict};

/// Frames a receiver holds before the oldest is shed.
pub const FRAMES_KEPT: usize = 2;
/// Detections a receiver holds before the oldest is shed.
pub const DETECTIONS_KEPT: usize = 16;

fn iox(what: &str, e: impl std::fmt::Debug) -> BridgeError {
    BridgeError::Ipc(ipc::IpcError {
        what: what.into(),
        detail: format!("{e:?}"),
    })
}

fn zenoh_err(what: String, e: impl std::fmt::Display) -> BridgeError {
    BridgeError::Zenoh {
        what,
        detail: e.to_string(),
    }
}

/// One stream's sending end on the link: numbers and envelopes each
/// message.
pub struct LinkSender {
    publisher: zenoh::pubsub::Publisher<'static>,
    stream: Stream,
    boot_id: u64,
    sequence: u64,
}

impl LinkSender {
    /// A sender of `stream` with its quality of service.
    pub fn declare(
        session: &zenoh::Session,
        stream: Stream,
        boot_id: u64,
    ) -> Result<Self, BridgeError> {
        let builder = session.declare_publisher(stream.key());
        let builder = match stream {
            Stream::Frames => builder
                .congestion_control(CongestionControl::Drop)
                .priority(Priority::DataLow),
            Stream::Detections => builder
                .congestion_control(CongestionControl::Block)
                .priority(Priority::RealTime)
                .express(true),
        };
        let publisher = builder
            .wait()
            .map_err(|e| zenoh_err(format!("publisher on {}", stream.key()), e))?;
        Ok(Self {
            publisher,
            stream,
            boot_id,
            sequence: 0,
        })
    }

    /// Sends an encoded message and counts it; one that could not be
    /// encoded is logged and skipped.
    fn send_encoded(
        &mut self,
        encoded: Result<Vec<u8>, PayloadError>,
        health: &mut BridgeHealth,
    ) -> Result<(), BridgeError> {
        match encoded {
            Ok(bytes) => {
                self.send(bytes)?;
                health.forwarded_out += 1;
                Ok(())
            }
            Err(e) => {
                tracing::warn!(
                    "a message for {} could not be encoded: {e}",
                    self.stream.key()
                );
                Ok(())
            }
        }
    }

    /// Sends `payload` as the stream's next message.
    pub fn send(&mut self, payload: Vec<u8>) -> Result<(), BridgeError> {
        self.sequence += 1;
        let envelope = Envelope {
            stream: self.stream,
            boot_id: self.boot_id,
            sequence: self.sequence,
        }
        .encode();
        self.publisher
            .put(payload)
            .attachment(envelope.to_vec())
            .wait()
            .map_err(|e| zenoh_err(format!("put on {}", self.stream.key()), e))
    }
}

/// One stream's receiving end on the link: keeps the newest messages,
/// refuses junk and duplicates.
pub struct LinkReceiver {
    subscriber: zenoh::pubsub::Subscriber<RingChannelHandler<Sample>>,
    stream: Stream,
    filter: SequenceFilter,
}

/// A message that passed the envelope and sequence checks.
pub struct Arrival {
    /// Its envelope.
    pub envelope: Envelope,
    /// Its payload bytes.
    pub payload: Vec<u8>,
}

impl LinkReceiver {
    /// A receiver of `stream`.
    pub fn declare(session: &zenoh::Session, stream: Stream) -> Result<Self, BridgeError> {
        let kept = match stream {
            Stream::Frames => FRAMES_KEPT,
            Stream::Detections => DETECTIONS_KEPT,
        };
        let subscriber = session
            .declare_subscriber(stream.key())
            .with(RingChannel::new(kept))
            .wait()
            .map_err(|e| zenoh_err(format!("subscriber on {}", stream.key()), e))?;
        Ok(Self {
            subscriber,
            stream,
            filter: SequenceFilter::default(),
        })
    }

    /// The next new message, waiting up to `wait` for one; junk and
    /// duplicates on the way are counted in `health` and skipped.
    pub fn next(&mut self, wait: Duration, health: &mut BridgeHealth) -> Option<Arrival> {
        let mut first = true;
        loop {
            let sample = if first && !wait.is_zero() {
                self.subscriber.recv_timeout(wait).ok().flatten()
            } else {
                self.subscriber.try_recv().ok().flatten()
            }?;
            first = false;
            let envelope = match self.envelope_of(&sample) {
                Ok(e) => e,
                Err(e) => {
                    tracing::debug!("refused on {}: {e}", self.stream.key());
                    health.invalid += 1;
                    continue;
                }
            };
            match self.filter.judge(envelope.boot_id, envelope.sequence) {
                Verdict::Duplicate => health.duplicates += 1,
                Verdict::New { lost } => {
                    health.lost += lost;
                    return Some(Arrival {
                        envelope,
                        payload: sample.payload().to_bytes().into_owned(),
                    });
                }
            }
        }
    }

    /// The envelope of `sample`, when it has one of this stream.
    fn envelope_of(&self, sample: &Sample) -> Result<Envelope, EnvelopeError> {
        let attachment = sample.attachment().ok_or(EnvelopeError::Missing)?;
        let envelope = Envelope::decode(&attachment.to_bytes())?;
        if envelope.stream == self.stream {
            Ok(envelope)
        } else {
            Err(EnvelopeError::OtherStream(envelope.stream))
        }
    }

    /// Takes `arrival` as published: later copies of it are duplicates.
    pub fn accept(&mut self, arrival: &Arrival) {
        self.filter
            .accept(arrival.envelope.boot_id, arrival.envelope.sequence);
    }

    /// Hands every new arrival within `wait` to `publish`, which decodes
    /// and publishes its payload, or refuses it (counted invalid, never
    /// accepted).
    pub fn drain(
        &mut self,
        wait: Duration,
        health: &mut BridgeHealth,
        mut publish: impl FnMut(&[u8]) -> Result<Result<(), PayloadError>, BridgeError>,
    ) -> Result<(), BridgeError> {
        let mut wait = wait;
        while let Some(arrival) = self.next(wait, health) {
            wait = Duration::ZERO;
            match publish(&arrival.payload)? {
                Ok(()) => {
                    self.accept(&arrival);
                    health.forwarded_in += 1;
                }
                Err(e) => {
                    tracing::debug!("refused from {}: {e}", self.stream.key());
                    health.invalid += 1;
                }
            }
        }
        Ok(())
    }
}

/// Frames from this host's camera service onto the link (robot side).
pub struct FramesOut {
    subscriber: Subscriber<Service, [u8], FrameHeader>,
    link: LinkSender,
}

impl FramesOut {
    /// Subscribes to `instance`'s camera frames.
    pub fn open(
        node: &iceoryx2::prelude::Node<Service>,
        instance: &str,
        link: LinkSender,
    ) -> Result<Self, BridgeError> {
        let subscriber = ipc::camera_frame(node, instance)?
            .subscriber_builder()
            .create()
            .map_err(|e| iox("camera frame subscriber", e))?;
        Ok(Self { subscriber, link })
    }

    /// Sends every frame waiting.
    pub fn pump(&mut self, health: &mut BridgeHealth) -> Result<(), BridgeError> {
        while let Some(sample) = self
            .subscriber
            .receive()
            .map_err(|e| iox("receive camera frame", e))?
        {
            self.link.send_encoded(
                payload::encode_frame(sample.user_header(), sample.payload()),
                health,
            )?;
        }
        Ok(())
    }
}

/// Detections from this host's vision onto the link (vision side).
pub struct DetectionsOut {
    subscriber: Subscriber<Service, Detections, ()>,
    link: LinkSender,
}

impl DetectionsOut {
    /// Subscribes to `instance`'s detections.
    pub fn open(
        node: &iceoryx2::prelude::Node<Service>,
        instance: &str,
        link: LinkSender,
    ) -> Result<Self, BridgeError> {
        let subscriber = ipc::detections(node, instance)?
            .subscriber_builder()
            .create()
            .map_err(|e| iox("detections subscriber", e))?;
        Ok(Self { subscriber, link })
    }

    /// Sends every detections message waiting.
    pub fn pump(&mut self, health: &mut BridgeHealth) -> Result<(), BridgeError> {
        while let Some(sample) = self
            .subscriber
            .receive()
            .map_err(|e| iox("receive detections", e))?
        {
            self.link
                .send_encoded(payload::encode_detections(&sample), health)?;
        }
        Ok(())
    }
}

/// Frames off the link into this host's camera service (vision side).
pub struct FramesIn {
    link: LinkReceiver,
    publisher: Publisher<Service, [u8], FrameHeader>,
}

impl FramesIn {
    /// Publishes into `instance`'s camera frames.
    pub fn open(
        node: &iceoryx2::prelude::Node<Service>,
        instance: &str,
        link: LinkReceiver,
    ) -> Result<Self, BridgeError> {
        let publisher = ipc::camera_frame(node, instance)?
            .publisher_builder()
            .initial_max_slice_len(MAX_FRAME_BYTES)
            .create()
            .map_err(|e| iox("camera frame publisher", e))?;
        Ok(Self { link, publisher })
    }

    /// Publishes what arrives within `wait`.
    pub fn pump(&mut self, wait: Duration, health: &mut BridgeHealth) -> Result<(), BridgeError> {
        let publisher = &self.publisher;
        self.link.drain(wait, health, |bytes| {
            let (header, pixels) = match payload::decode_frame(bytes) {
                Ok(f) => f,
                Err(e) => return Ok(Err(e)),
            };
            let mut sample = publisher
                .loan_slice_uninit(pixels.len())
                .map_err(|e| iox("loan camera frame", e))?;
            *sample.user_header_mut() = header;
            sample
                .write_from_slice(pixels)
                .send()
                .map_err(|e| iox("publish camera frame", e))?;
            Ok(Ok(()))
        })
    }
}

/// Detections off the link into this host's detections service (robot
/// side).
pub struct DetectionsIn {
    link: LinkReceiver,
    publisher: Publisher<Service, Detections, ()>,
}

impl DetectionsIn {
    /// Publishes into `instance`'s detections.
    pub fn open(
        node: &iceoryx2::prelude::Node<Service>,
        instance: &str,
        link: LinkReceiver,
    ) -> Result<Self, BridgeError> {
        let publisher = ipc::detections(node, instance)?
            .publisher_builder()
            .create()
            .map_err(|e| iox("detections publisher", e))?;
        Ok(Self { link, publisher })
    }

    /// Publishes what arrives within `wait`.
    pub fn pump(&mut self, wait: Duration, health: &mut BridgeHealth) -> Result<(), BridgeError> {
        let publisher = &self.publisher;
        self.link.drain(wait, health, |bytes| {
            let d = match payload::decode_detections(bytes) {
                Ok(d) => d,
                Err(e) => return Ok(Err(e)),
            };
            publisher
                .send_copy(d)
                .map_err(|e| iox("publish detections", e))?;
            Ok(Ok(()))
        })
    }
}

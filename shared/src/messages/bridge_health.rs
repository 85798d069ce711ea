//! Health of a Zenoh bridge between two hosts' iceoryx2 instances,
//! published by each bridge a few times per second.

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use serde::{Deserialize, Serialize};

use super::{MessageError, Validate, check_finite64, check_flag, check_known, flag, wire_enum};

wire_enum! {
    /// Which host a bridge stands on.
    pub enum BridgeSide {
        /// The robot PC: camera frames go out, detections come in.
        Robot = 0,
        /// The vision PC: frames come in, detections go out.
        Vision = 1,
    }
}

/// Counters of one bridge since it started. Everything it took in is in
/// exactly one of `forwarded_in`, `duplicates`, `invalid`; `lost` counts
/// sequence numbers that never arrived.
///
/// 72 bytes ([`BridgeHealth::SIZE_BYTES`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ZeroCopySend)]
#[type_name("robochop::BridgeHealth")]
pub struct BridgeHealth {
    /// Seconds since the bridge started.
    pub uptime_s: f64,
    /// Random per start; the peer sees a new one after a restart.
    pub boot_id: u64,
    /// Messages taken from iceoryx2 and sent over the link.
    pub forwarded_out: u64,
    /// Messages received over the link and published into iceoryx2.
    pub forwarded_in: u64,
    /// Received again, or older than one already published: dropped.
    pub duplicates: u64,
    /// Received but refused (bad envelope, payload failing its checks).
    pub invalid: u64,
    /// Sequence numbers skipped by the peer's stream (dropped on the way,
    /// frames shed under congestion or while the link was down).
    pub lost: u64,
    /// Times the link went down since start.
    pub link_losses: u32,
    /// Zenoh peers connected now.
    pub peers: u32,
    /// [`BridgeSide`] value; read with [`BridgeHealth::side`].
    pub side: u8,
    /// 1 while at least one peer is connected.
    pub link_up: u8,
    /// Zero.
    pub reserved: [u8; 6],
}

impl BridgeHealth {
    /// `size_of::<BridgeHealth>()`; changing the layout must be deliberate.
    pub const SIZE_BYTES: usize = 72;

    /// Nothing forwarded yet, no peer.
    pub const fn new(side: BridgeSide, boot_id: u64) -> Self {
        Self {
            uptime_s: 0.0,
            boot_id,
            forwarded_out: 0,
            forwarded_in: 0,
            duplicates: 0,
            invalid: 0,
            lost: 0,
            link_losses: 0,
            peers: 0,
            side: side.to_u8(),
            link_up: 0,
            reserved: [0; 6],
        }
    }

    /// The side, or `None` for a value no variant has.
    pub const fn side(&self) -> Option<BridgeSide> {
        BridgeSide::from_u8(self.side)
    }

    /// True while a peer is connected.
    pub const fn link_up(&self) -> bool {
        flag(self.link_up)
    }
}

const _: () = assert!(core::mem::size_of::<BridgeHealth>() == BridgeHealth::SIZE_BYTES);

impl Validate for BridgeHealth {
    fn validate(&self) -> Result<(), MessageError> {
        check_finite64("uptime_s", &[self.uptime_s])?;
        if self.uptime_s < 0.0 {
            return Err(MessageError::Inconsistent {
                field: "uptime_s",
                why: "negative",
            });
        }
        check_known("side", self.side, self.side().is_some())?;
        check_flag("link_up", self.link_up)?;
        if self.link_up() != (self.peers > 0) {
            return Err(MessageError::Inconsistent {
                field: "link_up",
                why: "the link is up exactly when a peer is connected",
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn postcard_round_trip_and_checks() {
        let mut h = BridgeHealth::new(BridgeSide::Vision, 0xdead_beef);
        h.uptime_s = 12.5;
        h.forwarded_in = 300;
        h.peers = 1;
        h.link_up = 1;
        let mut buf = [0u8; 2 * BridgeHealth::SIZE_BYTES];
        let bytes = postcard::to_slice(&h, &mut buf).expect("fits");
        let back: BridgeHealth = postcard::from_bytes(bytes).expect("decodes");
        assert_eq!(back, h);
        assert_eq!(back.validate(), Ok(()));
        assert_eq!(back.side(), Some(BridgeSide::Vision));

        let mut bad = h;
        bad.side = 7;
        assert!(bad.validate().is_err());
        let mut bad = h;
        bad.peers = 0;
        assert!(bad.validate().is_err(), "up with no peer");
        let mut bad = h;
        bad.uptime_s = f64::NAN;
        assert!(bad.validate().is_err());
    }
}

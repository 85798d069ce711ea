//! The Zenoh session between the two bridges: peer mode, one static TCP
//! endpoint (the robot side listens on it, the vision side connects to
//! it), no scouting, and a short lease so a lost link is noticed within
//! about a second rather than Zenoh's default ten.

use std::net::SocketAddr;
use std::time::Duration;

use robochop_shared::messages::BridgeSide;
use zenoh::Wait;

use crate::BridgeError;

/// Default lease of the link: a peer silent this long is gone.
pub const DEFAULT_LEASE: Duration = Duration::from_millis(1000);

/// Default endpoint: Zenoh's usual port on loopback.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";

/// The loopback address bridges on one machine use
/// ([`Endpoint::free_loopback`]).
pub const ONE_MACHINE_ADDRESS: std::net::Ipv4Addr = std::net::Ipv4Addr::new(127, 0, 0, 3);

/// A checked `tcp/<ip>:<port>` endpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Endpoint(pub SocketAddr);

impl std::str::FromStr for Endpoint {
    type Err = BridgeError;

    /// `tcp/192.168.1.20:7447`, or the address alone.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let addr = s.strip_prefix("tcp/").unwrap_or(s);
        addr.parse::<SocketAddr>()
            .map(Endpoint)
            .map_err(|_| BridgeError::Endpoint {
                given: s.to_string(),
            })
    }
}

impl Endpoint {
    /// A loopback endpoint on a port free now (taken from the system and
    /// released at once), for bridges on one machine: tests, the demo,
    /// the bench. It is on [`ONE_MACHINE_ADDRESS`], not 127.0.0.1: a
    /// vision side keeps reconnecting to its endpoint while the robot side
    /// is away, and once the port is released another program (a fake FCI
    /// robot in a parallel test) may listen on it; on an address of their
    /// own the bridges cannot reach it.
    pub fn free_loopback() -> std::io::Result<Endpoint> {
        std::net::TcpListener::bind((ONE_MACHINE_ADDRESS, 0))
            .and_then(|l| l.local_addr())
            .map(Endpoint)
    }
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "tcp/{}", self.0)
    }
}

/// How this host's bridge reaches the other.
#[derive(Debug, Clone, Copy)]
pub struct LinkConfig {
    /// Which host this is: the robot side listens, the vision side connects.
    pub side: BridgeSide,
    /// The robot side's address.
    pub endpoint: Endpoint,
    /// A peer silent this long is taken as gone.
    pub lease: Duration,
}

impl LinkConfig {
    /// The Zenoh configuration of this side, as JSON5.
    pub fn json5(&self) -> String {
        let ep = self.endpoint;
        let (listen, connect) = match self.side {
            BridgeSide::Robot => (format!("[\"{ep}\"]"), "[]".to_string()),
            BridgeSide::Vision => ("[]".to_string(), format!("[\"{ep}\"]")),
        };
        // Keep-alives every quarter lease (Zenoh's rule); reconnect tries
        // from 100 ms up to every 500 ms, so a restarted robot side is
        // found again within half a second of it listening.
        format!(
            r#"{{
  mode: "peer",
  listen: {{ endpoints: {listen}, timeout_ms: 0, exit_on_failure: true }},
  connect: {{
    endpoints: {connect},
    timeout_ms: -1,
    exit_on_failure: false,
    retry: {{ period_init_ms: 100, period_max_ms: 500, period_increase_factor: 2 }},
  }},
  scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }},
  transport: {{ link: {{ tx: {{ lease: {lease}, keep_alive: 4 }} }} }},
}}"#,
            lease = self.lease.as_millis().max(100)
        )
    }

    /// Opens the session. The robot side fails at once if it cannot
    /// listen on the endpoint; the vision side returns at once and keeps
    /// trying to connect in the background.
    pub fn open(&self) -> Result<zenoh::Session, BridgeError> {
        let config = zenoh::Config::from_json5(&self.json5()).map_err(|e| BridgeError::Zenoh {
            what: "configuration".into(),
            detail: e.to_string(),
        })?;
        zenoh::open(config).wait().map_err(|e| BridgeError::Zenoh {
            what: match self.side {
                BridgeSide::Robot => format!("listening on {}", self.endpoint),
                BridgeSide::Vision => format!("connecting to {}", self.endpoint),
            },
            detail: e.to_string(),
        })
    }
}

/// Zenoh peers the session is connected to now.
pub fn peer_count(session: &zenoh::Session) -> u32 {
    let n = session.info().peers_zid().wait().count();
    u32::try_from(n).unwrap_or(u32::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_checked() {
        let e: Endpoint = "tcp/127.0.0.1:7447".parse().expect("valid");
        assert_eq!(e.to_string(), "tcp/127.0.0.1:7447");
        let e: Endpoint = "192.168.1.20:7447".parse().expect("valid");
        assert_eq!(e.to_string(), "tcp/192.168.1.20:7447");
        let err = "udp/1.2.3.4:5".parse::<Endpoint>().expect_err("not tcp");
        assert!(err.to_string().contains("udp/1.2.3.4:5"), "{err}");
        assert!("tcp/host:7447".parse::<Endpoint>().is_err());
    }

    #[test]
    fn both_sides_have_configurations_zenoh_accepts() {
        for side in [BridgeSide::Robot, BridgeSide::Vision] {
            let c = LinkConfig {
                side,
                endpoint: "tcp/127.0.0.1:7447".parse().expect("valid"),
                lease: DEFAULT_LEASE,
            };
            zenoh::Config::from_json5(&c.json5())
                .unwrap_or_else(|e| panic!("{side:?}: {e}\n{}", c.json5()));
        }
    }
}

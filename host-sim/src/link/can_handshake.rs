//! The plant side of the CAN configuration handshake (`maglev_shared::can::handshake`) over any
//! frame port: used by the `can:<iface>` link on SocketCAN and by `can-loopback` on its
//! in-memory bus, once, inside the link's `open`, before the first tick.

use std::time::{Duration, Instant};

use maglev_shared::can::handshake::{ConfigSet, Initiator, Outcome, is_handshake};

use super::LinkError;
use crate::amplifier::BusFrame;

/// Interval of re-sending the request while the controller has not answered (its socket may
/// not have been open when it was first sent; vcan keeps nothing).
pub const REQUEST_RESEND: Duration = Duration::from_millis(200);

/// After a digest mismatch, how long the controller's items may take to arrive.
pub const ITEMS_TIMEOUT: Duration = Duration::from_secs(1);

/// Where a handshake stands, for either side's wait loop: `Ok(true)` agreed, `Ok(false)` still
/// pending, `Err` ([`LinkError::ConfigMismatch`]) the ends differ.
pub fn settled(outcome: Outcome, link: &str) -> Result<bool, LinkError> {
    match outcome {
        Outcome::Agreed => Ok(true),
        Outcome::Mismatch(mismatch) => Err(LinkError::ConfigMismatch {
            link: link.to_string(),
            mismatch,
        }),
        Outcome::Pending => Ok(false),
    }
}

/// A frame port the plant side talks through.
pub trait HandshakePort {
    /// Send one frame.
    fn send(&mut self, frame: &BusFrame) -> Result<(), LinkError>;
    /// The next frame, waiting until `deadline`; `Ok(None)`: nothing by then.
    fn recv_until(&mut self, deadline: Instant) -> Result<Option<BusFrame>, LinkError>;
    /// An error if the controller is known to be gone (a spawned process that exited).
    fn check_peer(&mut self) -> Result<(), LinkError> {
        Ok(())
    }
}

/// Run the plant side until both ends agree (`Ok`), they differ
/// ([`LinkError::ConfigMismatch`] naming the first differing item), or no controller answers
/// within `timeout` ([`LinkError::PeerDead`], `hint` says what to check).
pub fn plant_side(
    port: &mut impl HandshakePort,
    own: &ConfigSet,
    link: &str,
    timeout: Duration,
    hint: &str,
) -> Result<(), LinkError> {
    let mut init = Initiator::new(*own);
    let start = Instant::now();
    let mut answered_at: Option<Instant> = None;
    let mut next_request = start;
    loop {
        let now = Instant::now();
        if answered_at.is_none() && now >= next_request {
            port.check_peer()?;
            if let Some(f) = init.request::<BusFrame>() {
                port.send(&f)?;
            }
            next_request = now + REQUEST_RESEND;
        }
        let outcome = match answered_at {
            Some(t) if now >= t + ITEMS_TIMEOUT => init.give_up(),
            _ => init.outcome(),
        };
        if settled(outcome, link)? {
            return Ok(());
        }
        if answered_at.is_none() && now >= start + timeout {
            return Err(LinkError::PeerDead {
                link: link.to_string(),
                detail: format!(
                    "no controller answered the configuration handshake within {timeout:?}; \
                     {hint}"
                ),
            });
        }
        let wait_until = match answered_at {
            Some(t) => t + ITEMS_TIMEOUT,
            None => next_request.min(start + timeout),
        };
        while let Some(f) = port.recv_until(wait_until)? {
            if !is_handshake(&f) {
                continue;
            }
            for reply in init.on_frame(&f) {
                port.send(&reply)?;
            }
            if init.answered() && answered_at.is_none() {
                answered_at = Some(Instant::now());
            }
            if init.outcome() != Outcome::Pending {
                break;
            }
        }
    }
}

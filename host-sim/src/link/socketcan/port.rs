//! [`SocketPort`]: the one SocketCAN endpoint both sides use (a `CanFdSocket`, non-blocking,
//! bus-off error frames enabled, enlarged receive buffer because vcan has no backpressure); it
//! converts to and from [`BusFrame`], sends every frame as CAN FD with BRS when the scenario's
//! `can.fd` is set, and writes the `--can-log`. Its failures name the interface and what to do.

use std::io;
use std::os::fd::AsRawFd;
use std::path::Path;
use std::time::{Duration, Instant};

use socketcan::id::FdFlags as SkFdFlags;
use socketcan::{
    CanAnyFrame, CanDataFrame, CanFdFrame, CanFdSocket, EmbeddedFrame, Socket, SocketOptions,
};

use crate::amplifier::BusFrame;
use crate::canlog::{self, CanLog, CanLogError, FdFlags};
use crate::link::LinkError;

/// Receive buffer asked for on every socket [bytes]: ~14 000 FD frames, far more than a tick.
const RCVBUF_BYTES: libc::c_int = 1 << 20;

/// Transmit retries on a full queue (ENOBUFS) before the bus counts as blocked.
const TX_RETRY: Duration = Duration::from_millis(20);

fn transport(link: &str, detail: impl Into<String>) -> LinkError {
    LinkError::Transport {
        link: link.to_string(),
        detail: detail.into(),
    }
}

/// Explain an error of opening or using a SocketCAN interface: what happened, what to do.
pub fn explain_io(iface: &str, what: &str, e: &io::Error) -> String {
    let hint = match e.raw_os_error() {
        Some(libc::ENODEV) | Some(libc::ENXIO) => format!(
            "interface `{iface}` does not exist: create it (vcan: `sudo modprobe vcan; sudo ip link \
             add dev {iface} type vcan; sudo ip link set {iface} up`) or name another with \
             --link can:<iface>"
        ),
        Some(libc::EAFNOSUPPORT) | Some(libc::EPROTONOSUPPORT) => "this kernel has no SocketCAN \
             (AF_CAN): `sudo modprobe can-raw`, or on machines without it run the guest test \
             scripts/vcan-guest/run.sh"
            .to_string(),
        Some(libc::EPERM) | Some(libc::EACCES) => format!(
            "permission denied on `{iface}`: run as a user allowed to open raw CAN sockets \
             (root or CAP_NET_RAW)"
        ),
        Some(libc::ENETDOWN) => {
            format!("interface `{iface}` is down: `sudo ip link set {iface} up`")
        }
        Some(libc::EINVAL) => format!(
            "`{iface}` rejected the frame: a CAN FD frame on a classic-only interface? set \
             can.fd=false or enable FD on the interface"
        ),
        Some(libc::ENOBUFS) => format!(
            "the transmit queue of `{iface}` stays full: the bus is blocked (bus-off, no other \
             node acknowledging, or a cable fault); check `ip -details link show {iface}`"
        ),
        _ => "check the interface with `ip -details link show`".to_string(),
    };
    format!("{what}: {e}; {hint}")
}

/// One SocketCAN endpoint: a non-blocking `CanFdSocket` plus the `--can-log`.
pub struct SocketPort {
    sock: CanFdSocket,
    iface: String,
    link: String,
    fd: Option<FdFlags>,
    log: Option<CanLog>,
    /// Frames received that were neither classic nor FD data frames (remote frames).
    pub foreign_frames: u64,
}

impl SocketPort {
    /// Open `iface`. `fd`: send every frame as CAN FD with BRS (the interface must have the FD
    /// MTU of 72). `log`: write every frame sent and received to this candump -L file. `link`
    /// is the link's name for error messages.
    pub fn open(iface: &str, fd: bool, log: Option<&Path>, link: &str) -> Result<Self, LinkError> {
        let sock = CanFdSocket::open(iface)
            .map_err(|e| transport(link, explain_io(iface, "cannot open the CAN socket", &e)))?;
        if fd {
            let mtu_path = format!("/sys/class/net/{iface}/mtu");
            if let Ok(text) = std::fs::read_to_string(&mtu_path) {
                let mtu: u32 = text.trim().parse().unwrap_or(0);
                if mtu < 72 {
                    return Err(transport(
                        link,
                        format!(
                            "interface `{iface}` has MTU {mtu}, so it carries no CAN FD frames; \
                             set can.fd=false in the scenario, or `sudo ip link set {iface} mtu 72` \
                             (vcan) / enable FD on the controller"
                        ),
                    ));
                }
            }
        }
        // Bus-off and controller problems arrive as error frames.
        let err_mask = libc::CAN_ERR_BUSOFF | libc::CAN_ERR_CRTL | libc::CAN_ERR_RESTARTED;
        sock.set_error_filter(err_mask)
            .map_err(|e| transport(link, explain_io(iface, "cannot enable bus-off reports", &e)))?;
        // vcan has no backpressure: a small receive buffer silently drops frames.
        if sock
            .set_socket_option_int(libc::SOL_SOCKET, libc::SO_RCVBUFFORCE, RCVBUF_BYTES)
            .is_err()
        {
            let _ = sock.set_socket_option_int(libc::SOL_SOCKET, libc::SO_RCVBUF, RCVBUF_BYTES);
        }
        sock.set_nonblocking(true).map_err(|e| {
            transport(
                link,
                explain_io(iface, "cannot make the socket non-blocking", &e),
            )
        })?;
        let log = match log {
            Some(p) => Some(CanLog::create(p, iface).map_err(|error| LinkError::CanLog {
                link: link.to_string(),
                error,
            })?),
            None => None,
        };
        Ok(Self {
            sock,
            iface: iface.to_string(),
            link: link.to_string(),
            fd: fd.then_some(FdFlags {
                brs: true,
                esi: false,
            }),
            log,
            foreign_frames: 0,
        })
    }

    /// Whether frames are sent as CAN FD.
    pub fn is_fd(&self) -> bool {
        self.fd.is_some()
    }

    /// Send one frame (as FD + BRS in FD mode). A full queue is retried for a short while.
    pub fn transmit(&mut self, frame: &BusFrame) -> Result<(), LinkError> {
        let frame = match self.fd {
            Some(flags) if !frame.is_fd() => frame.clone().into_fd(flags),
            _ => frame.clone(),
        };
        let any: CanAnyFrame = match frame.fd_flags() {
            Some(flags) => {
                let mut sk = SkFdFlags::empty();
                if flags.brs {
                    sk |= SkFdFlags::BRS;
                }
                if flags.esi {
                    sk |= SkFdFlags::ESI;
                }
                CanFdFrame::with_flags(frame.id(), frame.data(), sk)
                    .map(CanAnyFrame::Fd)
                    .ok_or_else(|| transport(&self.link, "CAN FD frame longer than 64 bytes"))?
            }
            None => CanDataFrame::new(frame.id(), frame.data())
                .map(CanAnyFrame::Normal)
                .ok_or_else(|| transport(&self.link, "classic frame longer than 8 bytes"))?,
        };
        let start = Instant::now();
        loop {
            match self.sock.write_frame(&any) {
                Ok(()) => break,
                Err(e)
                    if (e.kind() == io::ErrorKind::WouldBlock
                        || e.raw_os_error() == Some(libc::ENOBUFS))
                        && start.elapsed() < TX_RETRY =>
                {
                    std::thread::sleep(Duration::from_micros(50));
                }
                Err(e) => {
                    return Err(transport(
                        &self.link,
                        explain_io(&self.iface, "cannot send a frame", &e),
                    ));
                }
            }
        }
        if let Some(log) = self.log.as_mut() {
            log.record(canlog::wall_clock(), &frame, frame.fd_flags());
        }
        Ok(())
    }

    /// The next frame, waiting until `deadline` (`None`: do not wait). `Ok(None)`: nothing.
    pub fn receive_until(
        &mut self,
        deadline: Option<Instant>,
    ) -> Result<Option<BusFrame>, LinkError> {
        loop {
            match self.sock.read_frame() {
                Ok(any) => {
                    let frame = match any {
                        CanAnyFrame::Normal(d) => BusFrame::classic(d.id(), d.data()),
                        CanAnyFrame::Fd(f) => BusFrame::fd(
                            f.id(),
                            f.data(),
                            FdFlags {
                                brs: f.is_brs(),
                                esi: f.is_esi(),
                            },
                        ),
                        CanAnyFrame::Error(e) => {
                            let bits = e.error_bits();
                            if bits & libc::CAN_ERR_BUSOFF != 0 {
                                return Err(transport(
                                    &self.link,
                                    format!(
                                        "`{}` went bus-off (error frame 0x{bits:08X}): check wiring, \
                                         termination and bit rates, then `sudo ip link set {} down; \
                                         sudo ip link set {} up` or enable restart-ms",
                                        self.iface, self.iface, self.iface
                                    ),
                                ));
                            }
                            // Controller warnings/restarts: not fatal; keep reading.
                            continue;
                        }
                        CanAnyFrame::Remote(_) => None,
                    };
                    match frame {
                        Some(f) => {
                            if let Some(log) = self.log.as_mut() {
                                log.record(canlog::wall_clock(), &f, f.fd_flags());
                            }
                            return Ok(Some(f));
                        }
                        None => {
                            self.foreign_frames += 1;
                            continue;
                        }
                    }
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                    let Some(deadline) = deadline else {
                        return Ok(None);
                    };
                    let now = Instant::now();
                    if now >= deadline {
                        return Ok(None);
                    }
                    self.wait_readable(deadline - now)?;
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => {
                    return Err(transport(
                        &self.link,
                        explain_io(&self.iface, "cannot receive", &e),
                    ));
                }
            }
        }
    }

    /// Block until a frame can be read or `deadline` passes (returns at once if one is queued).
    pub fn wait_readable_until(&self, deadline: Instant) -> Result<(), LinkError> {
        let now = Instant::now();
        if now >= deadline {
            return Ok(());
        }
        self.wait_readable(deadline - now)
    }

    fn wait_readable(&self, timeout: Duration) -> Result<(), LinkError> {
        let mut pfd = libc::pollfd {
            fd: self.sock.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        // Round up so a sub-millisecond wait still sleeps instead of spinning.
        let ms = timeout.as_micros().div_ceil(1000).min(i32::MAX as u128) as libc::c_int;
        // SAFETY: `pfd` is a valid pollfd for the duration of the call; nfds = 1.
        let rc = unsafe { libc::poll(&mut pfd, 1, ms) };
        if rc < 0 {
            let e = io::Error::last_os_error();
            if e.kind() != io::ErrorKind::Interrupted {
                return Err(transport(
                    &self.link,
                    explain_io(&self.iface, "poll failed", &e),
                ));
            }
        }
        Ok(())
    }

    /// Flush the log; its first write error, if any.
    pub fn flush_log(&mut self) -> Result<(), CanLogError> {
        match self.log.as_mut() {
            Some(l) => l.flush(),
            None => Ok(()),
        }
    }

    /// Frames written to the log so far.
    pub fn logged_frames(&self) -> u64 {
        self.log.as_ref().map_or(0, |l| l.frames())
    }
}

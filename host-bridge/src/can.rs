//! SocketCAN access. Linux only at run time; compiles everywhere `socketcan` does.

use std::io;
use std::time::Duration;

use protocol::Frame;
use socketcan::{CanFrame, CanSocket, EmbeddedFrame, Socket, StandardId};

/// How to make a test interface; printed with every "no such interface" error.
pub const VCAN_HINT: &str = "to test without hardware create a virtual CAN interface: \
sudo modprobe vcan && sudo ip link add dev vcan0 type vcan && sudo ip link set up vcan0";

/// Why a CAN interface cannot be used; each names it.
#[derive(Debug)]
pub enum CanError {
    /// Empty, with a `/`, or longer than an interface name can be.
    InvalidName(String),
    /// No interface of that name (the message says how to make a vcan).
    NoSuchInterface(String),
    /// The socket could not be opened or bound.
    Open {
        /// The interface.
        iface: String,
        /// Why.
        source: io::Error,
    },
}

impl std::fmt::Display for CanError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::InvalidName(n) => write!(f, "invalid interface name {n:?}"),
            Self::NoSuchInterface(n) => write!(f, "CAN interface {n:?} does not exist; {VCAN_HINT}"),
            Self::Open { iface, source } => write!(
                f,
                "cannot open CAN interface {iface:?}: {source} (kernel without SocketCAN?); {VCAN_HINT}"
            ),
        }
    }
}

impl std::error::Error for CanError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Open { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Checks that the interface exists before opening it, so the error names it clearly even
/// on kernels without AF_CAN.
pub fn check_iface(name: &str) -> Result<(), CanError> {
    if name.is_empty() || name.contains('/') || name.len() > 15 {
        return Err(CanError::InvalidName(name.into()));
    }
    if std::path::Path::new("/sys/class/net").join(name).exists() {
        Ok(())
    } else {
        Err(CanError::NoSuchInterface(name.into()))
    }
}

/// An open CAN socket.
pub struct Can {
    sock: CanSocket,
    /// Interface name.
    pub iface: String,
}

impl Can {
    /// Opens `iface` (error names it and says how to create a vcan).
    pub fn open(iface: &str) -> Result<Self, CanError> {
        check_iface(iface)?;
        let sock = CanSocket::open(iface).map_err(|source| CanError::Open { iface: iface.into(), source })?;
        Ok(Self { sock, iface: iface.to_string() })
    }

    /// Sends one frame.
    pub fn send(&self, f: &Frame) -> io::Result<()> {
        let id = StandardId::new(f.id & 0x7FF).unwrap_or(StandardId::ZERO);
        let frame = CanFrame::new(id, f.payload())
            .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "bad frame"))?;
        self.sock.write_frame(&frame)
    }

    /// Receives one frame or `Ok(None)` on timeout. Frames this bus never uses (extended,
    /// remote, error frames) come back as `Err` with a description, for counting.
    pub fn recv(&self, timeout: Duration) -> io::Result<Option<Result<Frame, OtherFrame>>> {
        match self.sock.read_frame_timeout(timeout) {
            Ok(f) => Ok(Some(match &f {
                CanFrame::Data(_) => Frame::from_can(&f).ok_or_else(|| OtherFrame::Extended(id_raw(&f))),
                CanFrame::Remote(_) => Err(OtherFrame::Remote),
                CanFrame::Error(_) => Err(OtherFrame::Error),
            })),
            Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => Ok(None),
            Err(e) => Err(e),
        }
    }
}

/// A frame this bus never uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OtherFrame {
    /// A data frame with an extended (29-bit) ID.
    Extended(u32),
    /// A remote frame.
    Remote,
    /// A CAN error frame.
    Error,
}

impl std::fmt::Display for OtherFrame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Extended(id) => write!(f, "extended-ID frame 0x{id:X} (not used on this bus)"),
            Self::Remote => f.write_str("remote frame (not used on this bus)"),
            Self::Error => f.write_str("CAN error frame"),
        }
    }
}

impl std::error::Error for OtherFrame {}

fn id_raw(f: &CanFrame) -> u32 {
    match f.id() {
        socketcan::Id::Standard(s) => u32::from(s.as_raw()),
        socketcan::Id::Extended(e) => e.as_raw(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_interface_error_names_it_and_says_how_to_make_one() {
        let e = check_iface("nosuchcan7").unwrap_err();
        assert!(matches!(&e, CanError::NoSuchInterface(n) if n == "nosuchcan7"), "{e}");
        assert_eq!(e.to_string(), format!("CAN interface \"nosuchcan7\" does not exist; {VCAN_HINT}"));
        let e = Can::open("nosuchcan7").err().unwrap();
        assert!(matches!(e, CanError::NoSuchInterface(_)), "{e}");
        assert!(matches!(check_iface("../etc"), Err(CanError::InvalidName(_))));
        assert!(check_iface("lo").is_ok());
    }
}

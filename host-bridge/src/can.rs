//! SocketCAN access. Linux only at run time; compiles everywhere `socketcan` does.

use std::io;
use std::time::Duration;

use protocol::Frame;
use socketcan::{CanFrame, CanSocket, EmbeddedFrame, Socket, StandardId};

/// How to make a test interface; printed with every "no such interface" error.
pub const VCAN_HINT: &str = "to test without hardware create a virtual CAN interface: \
sudo modprobe vcan && sudo ip link add dev vcan0 type vcan && sudo ip link set up vcan0";

/// Checks that the interface exists before opening it, so the error names it clearly even
/// on kernels without AF_CAN.
pub fn check_iface(name: &str) -> Result<(), String> {
    if name.is_empty() || name.contains('/') || name.len() > 15 {
        return Err(format!("invalid interface name {name:?}"));
    }
    if std::path::Path::new("/sys/class/net").join(name).exists() {
        Ok(())
    } else {
        Err(format!("CAN interface {name:?} does not exist; {VCAN_HINT}"))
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
    pub fn open(iface: &str) -> Result<Self, String> {
        check_iface(iface)?;
        let sock = CanSocket::open(iface).map_err(|e| {
            format!("cannot open CAN interface {iface:?}: {e} (kernel without SocketCAN?); {VCAN_HINT}")
        })?;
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
    pub fn recv(&self, timeout: Duration) -> io::Result<Option<Result<Frame, String>>> {
        match self.sock.read_frame_timeout(timeout) {
            Ok(f) => Ok(Some(match &f {
                CanFrame::Data(_) => Frame::from_can(&f)
                    .ok_or_else(|| format!("extended-ID frame 0x{:X} (not used on this bus)", id_raw(&f))),
                CanFrame::Remote(_) => Err("remote frame (not used on this bus)".into()),
                CanFrame::Error(_) => Err("CAN error frame".into()),
            })),
            Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => Ok(None),
            Err(e) => Err(e),
        }
    }
}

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
        assert!(e.contains("\"nosuchcan7\""), "{e}");
        assert!(e.contains("ip link add dev vcan0 type vcan"), "{e}");
        let e = Can::open("nosuchcan7").err().unwrap();
        assert!(e.contains("nosuchcan7") && e.contains("vcan"), "{e}");
        assert!(check_iface("../etc").is_err());
        assert!(check_iface("lo").is_ok());
    }
}

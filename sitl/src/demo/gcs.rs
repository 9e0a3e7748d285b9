//! The demo's ground station: one UDP socket on loopback that talks MAVLink to the SITL as
//! QGroundControl or MAVProxy would (system id 255), so everything it says to the daemon is
//! routed through the vehicle. It sends HEARTBEAT, COMMAND_LONG and PARAM_SET, and hands back
//! every frame it receives, so the caller can keep its own record. It neither waits nor decides:
//! the demo's loop does that.

use depthhold::link::dialect::{self as apm, MavCmd, MavMessage, MavModeFlag, MavState, MavType};
use depthhold::link::frame::{Decoded, FrameEncoder, decode_datagram_into};
use depthhold::link::messages::{self, command_long, header, heartbeat};
use depthhold::params::ParamKind;
use depthhold_vehicle::serve::transient_recv_error;
use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

/// The ground station's MAVLink identity: a GCS system id, MAV_COMP_ID_MISSIONPLANNER.
pub const GCS_SYSID: u8 = 255;
pub const GCS_COMPID: u8 = 190;
/// Datagrams one [`Gcs::receive`] takes at most.
pub const MAX_BATCH: usize = 512;

/// Why the ground station could not talk.
#[derive(Debug, thiserror::Error)]
pub enum GcsError {
    #[error("ground station socket: {0}")]
    Socket(#[from] std::io::Error),
    #[error("cannot encode {what}: {reason}")]
    Encode { what: String, reason: String },
}

pub struct Gcs {
    socket: UdpSocket,
    vehicle: SocketAddr,
    encoder: FrameEncoder,
    buf: Vec<u8>,
    frames: Vec<Decoded>,
}

impl Gcs {
    /// A ground station of the vehicle at `vehicle`, announced with a first HEARTBEAT.
    pub fn connect(vehicle: SocketAddr) -> Result<Self, GcsError> {
        let socket = UdpSocket::bind(("127.0.0.1", 0))?;
        let mut gcs = Self {
            socket,
            vehicle,
            encoder: FrameEncoder::default(),
            buf: vec![0; 65_536],
            frames: Vec::new(),
        };
        gcs.heartbeat()?;
        Ok(gcs)
    }

    fn send(&mut self, what: &str, msg: &MavMessage) -> Result<(), GcsError> {
        let bytes = self
            .encoder
            .encode(&header(GCS_SYSID, GCS_COMPID), msg)
            .map_err(|e| GcsError::Encode {
                what: what.to_string(),
                reason: e.to_string(),
            })?;
        self.socket.send_to(&bytes, self.vehicle)?;
        Ok(())
    }

    /// A GCS HEARTBEAT (keeps this client in the vehicle's routing table).
    pub fn heartbeat(&mut self) -> Result<(), GcsError> {
        let hb = heartbeat(
            MavType::MAV_TYPE_GCS,
            apm::MavAutopilot::MAV_AUTOPILOT_INVALID,
            MavModeFlag::empty(),
            0,
            MavState::MAV_STATE_ACTIVE,
        );
        self.send("HEARTBEAT", &hb)
    }

    /// COMMAND_LONG to (`system`, `component`).
    pub fn command(
        &mut self,
        system: u8,
        component: u8,
        cmd: MavCmd,
        params: [f32; 7],
    ) -> Result<(), GcsError> {
        self.send(
            &format!("{cmd:?}"),
            &command_long(system, component, cmd, params),
        )
    }

    /// PARAM_SET of `name` on (`system`, `component`), typed as `kind`.
    pub fn param_set(
        &mut self,
        system: u8,
        component: u8,
        name: &str,
        value: f32,
        kind: ParamKind,
    ) -> Result<(), GcsError> {
        let param_id = messages::param_id(name).map_err(|e| GcsError::Encode {
            what: format!("PARAM_SET {name}"),
            reason: e.to_string(),
        })?;
        let msg = MavMessage::PARAM_SET(apm::PARAM_SET_DATA {
            param_value: value,
            target_system: system,
            target_component: component,
            param_id,
            param_type: messages::param_type(kind),
        });
        self.send(&format!("PARAM_SET {name}"), &msg)
    }

    /// Every frame that arrives within `wait`: waits for the first datagram at most that
    /// long, then takes whatever else is already waiting (at most [`MAX_BATCH`] datagrams).
    pub fn receive(&mut self, wait: Duration) -> Result<std::vec::Drain<'_, Decoded>, GcsError> {
        self.frames.clear();
        self.socket
            .set_read_timeout(Some(wait.max(Duration::from_micros(100))))?;
        if self.recv_one()? {
            self.socket.set_nonblocking(true)?;
            let mut batch = 1;
            let more = loop {
                if batch >= MAX_BATCH {
                    break Ok(());
                }
                match self.recv_one() {
                    Ok(true) => batch += 1,
                    Ok(false) => break Ok(()),
                    Err(e) => break Err(e),
                }
            };
            self.socket.set_nonblocking(false)?;
            more?;
        }
        Ok(self.frames.drain(..))
    }

    /// One datagram decoded into `frames`; false when none was waiting.
    fn recv_one(&mut self) -> Result<bool, GcsError> {
        match self.socket.recv_from(&mut self.buf) {
            Ok((n, _)) => {
                decode_datagram_into(&self.buf[..n], &mut self.frames);
                Ok(true)
            }
            // ConnectionRefused: an ICMP port-unreachable from a vehicle that is not up yet.
            Err(e) if transient_recv_error(e.kind()) => Ok(false),
            Err(e) => Err(e.into()),
        }
    }
}

//! A scripted ArduSub stand-in on a loopback UDP socket, for the daemon tests that need a peer
//! but not a simulated vehicle: HEARTBEAT at 1 Hz, ATTITUDE and SCALED_PRESSURE2 at 50 Hz of
//! a depth the test sets, COMMAND_ACKs for SET_MESSAGE_INTERVAL and DO_SET_SERVO, the servo
//! values it was commanded, and everything the daemon sent. Messages a test "sends from the
//! ground station" go out on the same socket with the GCS's header, as a router would forward
//! them. Every wait is bounded (by [`LIMIT`] of wall time: a daemon that never answers).

use crate::{LIMIT, SURFACE_HPA};
use depthhold::link::dialect::{self as apm, MavCmd, MavMessage, MavResult, MavState};
use depthhold::link::frame::{FrameEncoder, decode_datagram};
use depthhold::link::messages::{self, header};
use depthhold::link::{MavHeader, MavlinkVersion};
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::net::UdpSocket;
use tokio::sync::mpsc;

#[derive(Debug, Default)]
pub struct Shared {
    pub armed: bool,
    pub depth: f64,
    pub pitch: f64,
    /// Servo outputs 1..=16 (index 0 = SERVO1).
    pub servo: [u16; 16],
    pub received: Vec<(MavHeader, MavMessage)>,
    pub peer: Option<SocketAddr>,
    pub time_boot_ms: u32,
    /// Stop sending telemetry (HEARTBEAT continues).
    pub silent: bool,
}

pub struct FakeVehicle {
    pub addr: SocketAddr,
    pub shared: Arc<Mutex<Shared>>,
    inject: mpsc::UnboundedSender<(MavHeader, MavMessage)>,
    task: tokio::task::JoinHandle<()>,
}

impl Drop for FakeVehicle {
    fn drop(&mut self) {
        self.task.abort();
    }
}

impl FakeVehicle {
    pub async fn start() -> Self {
        let socket = UdpSocket::bind("127.0.0.1:0").await.unwrap();
        let addr = socket.local_addr().unwrap();
        let shared = Arc::new(Mutex::new(Shared {
            servo: [1500; 16],
            ..Shared::default()
        }));
        let (inject, mut rx) = mpsc::unbounded_channel::<(MavHeader, MavMessage)>();
        let s = shared.clone();
        let task = tokio::spawn(async move {
            let mut enc = FrameEncoder::new(MavlinkVersion::V2);
            let mut buf = vec![0u8; 4096];
            let mut tick = tokio::time::interval(Duration::from_millis(20));
            let mut n: u64 = 0;
            loop {
                tokio::select! {
                    r = socket.recv_from(&mut buf) => {
                        let Ok((len, from)) = r else { continue };
                        let mut replies = Vec::new();
                        {
                            let mut st = s.lock().unwrap();
                            st.peer = Some(from);
                            for d in decode_datagram(&buf[..len]) {
                                if let MavMessage::COMMAND_LONG(c) = &d.msg {
                                    match c.command {
                                        MavCmd::MAV_CMD_DO_SET_SERVO => {
                                            let ch = c.param1 as usize;
                                            if (1..=16).contains(&ch) {
                                                st.servo[ch - 1] = c.param2 as u16;
                                            }
                                            replies.push(messages::command_ack(c.command, MavResult::MAV_RESULT_ACCEPTED));
                                        }
                                        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                                            replies.push(messages::command_ack(c.command, MavResult::MAV_RESULT_ACCEPTED));
                                        }
                                        _ => {}
                                    }
                                }
                                st.received.push((d.header, d.msg));
                            }
                        }
                        for m in replies {
                            let bytes = enc.encode(&header(1, 1), &m).unwrap();
                            let _ = socket.send_to(&bytes, from).await;
                        }
                    }
                    m = rx.recv() => {
                        let Some((h, m)) = m else { break };
                        let peer = s.lock().unwrap().peer;
                        if let Some(p) = peer {
                            let bytes = enc.encode(&h, &m).unwrap();
                            let _ = socket.send_to(&bytes, p).await;
                        }
                    }
                    _ = tick.tick() => {
                        n += 1;
                        let (peer, msgs) = {
                            let mut st = s.lock().unwrap();
                            st.time_boot_ms += 20;
                            let ms = st.time_boot_ms;
                            let mut msgs = Vec::new();
                            if n % 50 == 1 {
                                msgs.push(crate::ardusub_heartbeat(st.armed, MavState::MAV_STATE_STANDBY));
                            }
                            if !st.silent {
                                msgs.push(MavMessage::SCALED_PRESSURE2(apm::SCALED_PRESSURE2_DATA {
                                    time_boot_ms: ms,
                                    // A live sensor's noise (0.1 mm of water): a reading
                                    // that never changes is a hung sensor (DH_FS_FROZEN).
                                    press_abs: (SURFACE_HPA + st.depth * 9800.0 * 1.0307 / 100.0
                                        + 0.01 * (n % 3) as f64) as f32,
                                    press_diff: 0.0,
                                    temperature: 1500,
                                    ..apm::SCALED_PRESSURE2_DATA::DEFAULT
                                }));
                                msgs.push(MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
                                    time_boot_ms: ms,
                                    pitch: st.pitch as f32,
                                    yaw: 1e-5 * (n % 3) as f32,
                                    ..apm::ATTITUDE_DATA::DEFAULT
                                }));
                            }
                            (st.peer, msgs)
                        };
                        if let Some(p) = peer {
                            for m in msgs {
                                let bytes = enc.encode(&header(1, 1), &m).unwrap();
                                let _ = socket.send_to(&bytes, p).await;
                            }
                        }
                    }
                }
            }
        });
        Self {
            addr,
            shared,
            inject,
            task,
        }
    }

    pub fn url(&self) -> String {
        format!("udpout:{}", self.addr)
    }

    /// Send as the ground station (sysid 255, compid 190), through the vehicle's socket.
    pub fn send_as_gcs(&self, msg: MavMessage) {
        let _ = self.inject.send((header(255, 190), msg));
    }

    /// Received messages matching `pick`, from index `from` on.
    pub fn received_since<T>(
        &self,
        from: usize,
        pick: impl Fn(&MavMessage) -> Option<T>,
    ) -> Vec<T> {
        let st = self.shared.lock().unwrap();
        st.received[from.min(st.received.len())..]
            .iter()
            .filter_map(|(_, m)| pick(m))
            .collect()
    }

    pub fn mark(&self) -> usize {
        self.shared.lock().unwrap().received.len()
    }

    /// Wait until `cond` holds over the shared state.
    pub async fn wait_for(&self, what: &str, cond: impl Fn(&Shared) -> bool) {
        let deadline = tokio::time::Instant::now() + LIMIT;
        loop {
            if cond(&self.shared.lock().unwrap()) {
                return;
            }
            assert!(
                tokio::time::Instant::now() < deadline,
                "timed out waiting for {what}"
            );
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    }

    /// Wait for a message matching `pick` received after `from`; returns it.
    pub async fn wait_msg<T>(
        &self,
        what: &str,
        from: usize,
        pick: impl Fn(&MavMessage) -> Option<T>,
    ) -> T {
        let deadline = tokio::time::Instant::now() + LIMIT;
        loop {
            if let Some(t) = self.received_since(from, &pick).into_iter().next() {
                return t;
            }
            assert!(
                tokio::time::Instant::now() < deadline,
                "timed out waiting for {what}"
            );
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    }
}

pub fn param_set(name: &str, value: f32) -> MavMessage {
    MavMessage::PARAM_SET(apm::PARAM_SET_DATA {
        param_value: value,
        target_system: 1,
        target_component: messages::DAEMON_COMPID,
        param_id: messages::param_id(name).unwrap(),
        param_type: apm::MavParamType::MAV_PARAM_TYPE_REAL32,
    })
}

/// The value of a PARAM_VALUE for `name`.
pub fn value_of(name: &str) -> impl Fn(&MavMessage) -> Option<(f32, u16, u16)> + '_ {
    move |m| match m {
        MavMessage::PARAM_VALUE(p) if messages::field_text(&p.param_id) == name => {
            Some((p.param_value, p.param_index, p.param_count))
        }
        _ => None,
    }
}

pub fn statustext(m: &MavMessage) -> Option<String> {
    match m {
        MavMessage::STATUSTEXT(s) => Some(messages::field_text(&s.text).into_owned()),
        _ => None,
    }
}

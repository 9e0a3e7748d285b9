//! MAVLink routing between the clients of one vehicle, with ArduPilot's rules
//! (`libraries/GCS_MAVLink/MAVLink_routing.cpp`, docs/reference/ardusub-mavlink.md §6.5). A pure table: it
//! learns which (sysid, compid) speaks through which client and decides, per packet, whether
//! the vehicle handles it and which clients it goes on to. It never sends anything and never
//! reads a clock: the caller passes `now` (any monotonic `Duration`, e.g. since start).
//!
//! Rules, for a packet arriving from client `from`:
//! - Every packet refreshes `from`; its (sysid, compid) is learned as reachable through `from`
//!   (not sysid 0, not the vehicle's own identity).
//! - The vehicle's own (sysid, compid) coming back (a loop): handled, never forwarded.
//! - RADIO, RADIO_STATUS, ADSB_VEHICLE: handled, never forwarded.
//! - HEARTBEAT: handled, and forwarded to every other client except those the same sender
//!   is known to speak through.
//! - No target field, or target (0, 0): handled, and forwarded to every other client (every
//!   one a sender has been learned on).
//! - Target (sysid 0, compid c ≠ 0): forwarded to every other client; handled only if c is our
//!   compid or there was nobody to forward it to.
//! - Target (our sysid, our compid): handled only.
//! - Target (our sysid, compid 0 or none): handled, and forwarded to every other client a
//!   component of our system was seen on.
//! - Target (our sysid, another compid): forwarded to the clients that compid was seen on; if
//!   none (or only the sender), handled by the vehicle (ArduPilot's `!forwarded && match_system`).
//! - Target (another sysid, any compid): forwarded to the clients that system was seen on; never
//!   handled; dropped when unknown.
//!
//! A packet never goes back to its sender, and at most once to a client.

use depthhold::link::messages::sender_system;
use mavlink::dialects::ardupilotmega::{
    ADSB_VEHICLE_DATA, HEARTBEAT_DATA, MavMessage, RADIO_STATUS_DATA,
};
use mavlink::{MavHeader, Message, MessageData};
use std::time::Duration;

/// RADIO (166): deprecated since 2013 (the dialect marks its struct so) but still sent by
/// some SiK radios; ArduPilot never forwards it.
const RADIO_ID: u32 = 166;

/// What to do with one packet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Route<K> {
    /// The vehicle processes it.
    pub handle_locally: bool,
    /// Send the packet, unchanged, to these clients (never the sender; each at most once).
    pub forward_to: Vec<K>,
}

#[derive(Debug, Clone)]
struct Client<K> {
    key: K,
    last_seen: Duration,
    /// (sysid, compid) pairs seen through this client.
    ids: Vec<(u8, u8)>,
}

/// The routing table of one vehicle, over client keys `K` (a `SocketAddr` in the SITL).
#[derive(Debug, Clone)]
pub struct Router<K> {
    sysid: u8,
    compid: u8,
    timeout: Duration,
    clients: Vec<Client<K>>,
}

impl<K: Copy + Eq> Router<K> {
    /// A table for the vehicle (`sysid`, `compid`); clients silent longer than `timeout` go
    /// at the next [`Self::expire`].
    pub fn new(sysid: u8, compid: u8, timeout: Duration) -> Self {
        Self {
            sysid,
            compid,
            timeout,
            clients: Vec::new(),
        }
    }

    pub fn set_identity(&mut self, sysid: u8, compid: u8) {
        self.sysid = sysid;
        self.compid = compid;
    }

    /// Learn from a packet that arrived from `from` at `now` and decide where it goes.
    pub fn route(
        &mut self,
        from: K,
        header: &MavHeader,
        msg: &MavMessage,
        now: Duration,
    ) -> Route<K> {
        let sender = sender_system(header).map(|s| (s, header.component_id));
        let own = (self.sysid, self.compid);
        self.touch(from, now);
        if sender == Some(own) {
            return local_only();
        }
        if let Some(id @ (sysid, _)) = sender
            && sysid != 0
        {
            self.learn(from, id);
        }
        let msgid = msg.message_id();
        if msgid == RADIO_ID || msgid == RADIO_STATUS_DATA::ID || msgid == ADSB_VEHICLE_DATA::ID {
            return local_only();
        }
        if msgid == HEARTBEAT_DATA::ID {
            let forward_to = self
                .clients
                .iter()
                .filter(|c| c.key != from && !sender.is_some_and(|id| c.ids.contains(&id)))
                .map(|c| c.key)
                .collect();
            return Route {
                handle_locally: true,
                forward_to,
            };
        }
        let (ts, tc) = (msg.target_system_id(), msg.target_component_id());
        let broadcast_system = matches!(ts, None | Some(0));
        let broadcast_component = matches!(tc, None | Some(0));
        let match_system = broadcast_system || ts == Some(self.sysid);
        let mut handle_locally = match_system && (broadcast_component || tc == Some(self.compid));
        if handle_locally && !broadcast_system && !broadcast_component {
            return local_only();
        }
        let forward_to: Vec<K> = self
            .clients
            .iter()
            .filter(|c| c.key != from)
            .filter(|c| {
                c.ids.iter().any(|&(s, comp)| {
                    broadcast_system
                        || (Some(s) == ts
                            && (broadcast_component || Some(comp) == tc || !match_system))
                })
            })
            .map(|c| c.key)
            .collect();
        if forward_to.is_empty() && match_system {
            handle_locally = true;
        }
        Route {
            handle_locally,
            forward_to,
        }
    }

    /// The clients a message the vehicle itself sends should reach: all of them for an
    /// untargeted or system-broadcast message, else those the target was seen on.
    pub fn outgoing(&self, msg: &MavMessage) -> Vec<K> {
        let (ts, tc) = (msg.target_system_id(), msg.target_component_id());
        if matches!(ts, None | Some(0)) {
            return self.clients().collect();
        }
        let broadcast_component = matches!(tc, None | Some(0));
        self.clients
            .iter()
            .filter(|c| {
                c.ids
                    .iter()
                    .any(|&(s, comp)| Some(s) == ts && (broadcast_component || Some(comp) == tc))
            })
            .map(|c| c.key)
            .collect()
    }

    /// The clients through which `(system, component)` has been seen: where an answer to its
    /// request goes when the answer itself names no target (PARAM_VALUE).
    pub fn clients_of(&self, system: u8, component: u8) -> Vec<K> {
        self.clients
            .iter()
            .filter(|c| c.ids.contains(&(system, component)))
            .map(|c| c.key)
            .collect()
    }

    /// Drop the clients silent for longer than the timeout at `now`; returns them.
    pub fn expire(&mut self, now: Duration) -> Vec<K> {
        let timeout = self.timeout;
        let mut gone = Vec::new();
        self.clients.retain(|c| {
            let alive = now.saturating_sub(c.last_seen) <= timeout;
            if !alive {
                gone.push(c.key);
            }
            alive
        });
        gone
    }

    /// Every live client, in the order they first spoke.
    pub fn clients(&self) -> impl Iterator<Item = K> + '_ {
        self.clients.iter().map(|c| c.key)
    }

    pub fn len(&self) -> usize {
        self.clients.len()
    }

    pub fn is_empty(&self) -> bool {
        self.clients.is_empty()
    }

    /// The (sysid, compid) pairs seen through `client`.
    pub fn components_on(&self, client: K) -> &[(u8, u8)] {
        self.clients
            .iter()
            .find(|c| c.key == client)
            .map_or(&[], |c| c.ids.as_slice())
    }

    fn touch(&mut self, key: K, now: Duration) {
        match self.clients.iter_mut().find(|c| c.key == key) {
            Some(c) => c.last_seen = now,
            None => self.clients.push(Client {
                key,
                last_seen: now,
                ids: Vec::new(),
            }),
        }
    }

    fn learn(&mut self, key: K, id: (u8, u8)) {
        if let Some(c) = self.clients.iter_mut().find(|c| c.key == key)
            && !c.ids.contains(&id)
        {
            c.ids.push(id);
        }
    }
}

fn local_only<K>() -> Route<K> {
    Route {
        handle_locally: true,
        forward_to: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use depthhold::link::messages::{command_long, companion_heartbeat};
    use mavlink::dialects::ardupilotmega::{
        self as apm, MavCmd, MavState, PARAM_REQUEST_LIST_DATA,
    };

    const VEHICLE: (u8, u8) = (1, 1);
    const GCS: char = 'g'; // 255/190
    const DAEMON: char = 'd'; // 1/192
    const TOOL: char = 't'; // 255/0 (pymavlink default-ish), third client
    const OTHER_VEHICLE: char = 'v'; // 2/1 behind another client

    fn h(sysid: u8, compid: u8) -> MavHeader {
        MavHeader {
            system_id: u32::from(sysid),
            component_id: compid,
            sequence: 0,
        }
    }

    fn t(s: u64) -> Duration {
        Duration::from_secs(s)
    }

    fn hb() -> MavMessage {
        companion_heartbeat(MavState::MAV_STATE_ACTIVE)
    }

    fn cmd(ts: u8, tc: u8) -> MavMessage {
        command_long(
            ts,
            tc,
            MavCmd::MAV_CMD_DO_SET_SERVO,
            [9.0, 1500.0, 0., 0., 0., 0., 0.],
        )
    }

    fn list(ts: u8, tc: u8) -> MavMessage {
        MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
            target_system: ts,
            target_component: tc,
        })
    }

    fn sorted(mut v: Vec<char>) -> Vec<char> {
        v.sort_unstable();
        v
    }

    /// Three clients that have each sent a heartbeat: GCS, daemon, a second GCS tool.
    fn table() -> Router<char> {
        let mut r = Router::new(VEHICLE.0, VEHICLE.1, t(10));
        r.route(GCS, &h(255, 190), &hb(), t(0));
        r.route(DAEMON, &h(1, 192), &hb(), t(0));
        r.route(TOOL, &h(254, 0), &hb(), t(0));
        r
    }

    #[test]
    fn an_answer_without_a_target_goes_only_to_the_asker() {
        let r = table();
        assert_eq!(r.clients_of(1, 192), [DAEMON]);
        assert_eq!(r.clients_of(255, 190), [GCS]);
        assert!(r.clients_of(255, 191).is_empty(), "a component never seen");
    }

    #[test]
    fn learns_every_sender() {
        let r = table();
        assert_eq!(r.clients().collect::<Vec<_>>(), [GCS, DAEMON, TOOL]);
        assert_eq!(r.components_on(DAEMON), [(1, 192)]);
        assert_eq!(r.components_on(GCS), [(255, 190)]);
        assert!(r.components_on('x').is_empty());
    }

    #[test]
    fn heartbeat_is_handled_and_goes_to_every_other_client() {
        let mut r = table();
        let route = r.route(GCS, &h(255, 190), &hb(), t(1));
        assert!(route.handle_locally);
        assert_eq!(sorted(route.forward_to), [DAEMON, TOOL]);
        // Not to a client the same sender is also seen through.
        r.route(TOOL, &h(255, 190), &hb(), t(1));
        let route = r.route(GCS, &h(255, 190), &hb(), t(2));
        assert_eq!(route.forward_to, [DAEMON]);
    }

    #[test]
    fn untargeted_and_sysid_zero_are_handled_and_broadcast_never_back() {
        let mut r = table();
        let status =
            depthhold::link::messages::statustext(apm::MavSeverity::MAV_SEVERITY_INFO, "hi")
                .remove(0);
        for msg in [status, cmd(0, 0), cmd(0, 1), list(0, 0)] {
            let route = r.route(DAEMON, &h(1, 192), &msg, t(1));
            assert!(route.handle_locally, "{msg:?}");
            assert_eq!(sorted(route.forward_to), [GCS, TOOL], "{msg:?}");
        }
        // All systems, one component that is not ours: passed on, not ours to handle...
        let route = r.route(DAEMON, &h(1, 192), &cmd(0, 5), t(1));
        assert_eq!(
            (route.handle_locally, sorted(route.forward_to)),
            (false, vec![GCS, TOOL])
        );
        // ...unless there is nobody to pass it to.
        let mut alone: Router<char> = Router::new(1, 1, t(10));
        let route = alone.route(GCS, &h(255, 190), &cmd(0, 5), t(0));
        assert_eq!(
            route,
            Route {
                handle_locally: true,
                forward_to: vec![]
            }
        );
    }

    #[test]
    fn packet_for_the_vehicle_itself_is_handled_only() {
        let mut r = table();
        let route = r.route(GCS, &h(255, 190), &cmd(1, 1), t(1));
        assert_eq!(
            route,
            Route {
                handle_locally: true,
                forward_to: vec![]
            }
        );
    }

    #[test]
    fn component_broadcast_on_our_system_reaches_our_components() {
        let mut r = table();
        let route = r.route(GCS, &h(255, 190), &list(1, 0), t(1));
        assert!(route.handle_locally);
        assert_eq!(
            route.forward_to,
            [DAEMON],
            "only where a component of sysid 1 lives"
        );
        // MANUAL_CONTROL has a target system but no component field: the same.
        let mc = MavMessage::MANUAL_CONTROL(apm::MANUAL_CONTROL_DATA {
            target: 1,
            ..apm::MANUAL_CONTROL_DATA::DEFAULT
        });
        let route = r.route(GCS, &h(255, 190), &mc, t(1));
        assert!(route.handle_locally);
        assert_eq!(route.forward_to, [DAEMON]);
    }

    #[test]
    fn packet_for_a_known_component_goes_only_there() {
        let mut r = table();
        let route = r.route(GCS, &h(255, 190), &list(1, 192), t(1));
        assert_eq!(
            route,
            Route {
                handle_locally: false,
                forward_to: vec![DAEMON]
            }
        );
        // And the answer path back: the daemon targets the GCS.
        let route = r.route(DAEMON, &h(1, 192), &cmd(255, 190), t(1));
        assert_eq!(
            route,
            Route {
                handle_locally: false,
                forward_to: vec![GCS]
            }
        );
    }

    #[test]
    fn our_sysid_and_unknown_compid_is_handled_locally() {
        let mut r = table();
        let route = r.route(GCS, &h(255, 190), &list(1, 193), t(1));
        assert_eq!(
            route,
            Route {
                handle_locally: true,
                forward_to: vec![]
            }
        );
        // Known only on the sender's own client: not sent back, so handled here.
        let route = r.route(DAEMON, &h(1, 192), &list(1, 192), t(1));
        assert_eq!(
            route,
            Route {
                handle_locally: true,
                forward_to: vec![]
            }
        );
    }

    #[test]
    fn another_system_is_forwarded_where_seen_and_never_handled() {
        let mut r = table();
        r.route(OTHER_VEHICLE, &h(2, 1), &hb(), t(0));
        // Any compid of system 2 goes to the client system 2 was seen on.
        for tc in [0, 1, 55] {
            let route = r.route(GCS, &h(255, 190), &cmd(2, tc), t(1));
            assert_eq!(
                route,
                Route {
                    handle_locally: false,
                    forward_to: vec![OTHER_VEHICLE]
                }
            );
        }
        // An unknown system: dropped.
        let route = r.route(GCS, &h(255, 190), &cmd(3, 1), t(1));
        assert_eq!(
            route,
            Route {
                handle_locally: false,
                forward_to: vec![]
            }
        );
    }

    #[test]
    fn own_identity_coming_back_is_not_learned_or_forwarded() {
        let mut r = table();
        let route = r.route(TOOL, &h(1, 1), &hb(), t(1));
        assert_eq!(
            route,
            Route {
                handle_locally: true,
                forward_to: vec![]
            }
        );
        assert!(!r.components_on(TOOL).contains(&(1, 1)));
        // sysid 0 senders are not learned either.
        r.route(TOOL, &h(0, 0), &hb(), t(1));
        assert!(!r.components_on(TOOL).contains(&(0, 0)));
    }

    #[test]
    fn radio_status_and_adsb_are_not_forwarded() {
        let mut r = table();
        let radio = MavMessage::RADIO_STATUS(apm::RADIO_STATUS_DATA::DEFAULT);
        let adsb = MavMessage::ADSB_VEHICLE(apm::ADSB_VEHICLE_DATA::DEFAULT);
        for m in [radio, adsb] {
            let route = r.route(GCS, &h(255, 190), &m, t(1));
            assert_eq!(
                route,
                Route {
                    handle_locally: true,
                    forward_to: vec![]
                }
            );
        }
    }

    #[test]
    fn silent_clients_expire_with_their_routes() {
        let mut r = table();
        r.route(GCS, &h(255, 190), &hb(), t(8));
        assert!(
            r.expire(t(10)).is_empty(),
            "exactly at the timeout: still there"
        );
        let gone = r.expire(t(11));
        assert_eq!(sorted(gone), [DAEMON, TOOL]);
        assert_eq!(r.clients().collect::<Vec<_>>(), [GCS]);
        // The daemon's route went with it: a packet for 1/192 is now the vehicle's.
        let route = r.route(GCS, &h(255, 190), &list(1, 192), t(12));
        assert_eq!(
            route,
            Route {
                handle_locally: true,
                forward_to: vec![]
            }
        );
        // Coming back re-learns.
        r.route(DAEMON, &h(1, 192), &hb(), t(13));
        let route = r.route(GCS, &h(255, 190), &list(1, 192), t(13));
        assert_eq!(route.forward_to, [DAEMON]);
    }

    #[test]
    fn outgoing_messages_of_the_vehicle() {
        let r = table();
        assert_eq!(r.outgoing(&hb()), [GCS, DAEMON, TOOL]);
        assert_eq!(r.outgoing(&cmd(1, 192)), [DAEMON]);
        assert_eq!(
            r.outgoing(&cmd(255, 0)),
            [GCS],
            "sysid 255 lives on the GCS client only"
        );
        assert!(r.outgoing(&cmd(9, 9)).is_empty());
    }

    #[test]
    fn thirty_two_bit_sender_is_a_client_but_no_route() {
        let mut r: Router<char> = Router::new(1, 1, t(10));
        let big = MavHeader {
            system_id: 70_000,
            component_id: 1,
            sequence: 0,
        };
        let route = r.route('b', &big, &hb(), t(0));
        assert!(route.handle_locally);
        assert_eq!(r.clients().collect::<Vec<_>>(), ['b']);
        assert!(r.components_on('b').is_empty());
    }
}

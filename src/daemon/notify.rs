//! systemd's service notifications (sd_notify(3)) without libsystemd: `READY=1` once the
//! daemon's tasks run, `WATCHDOG=1` from the control loop at half of `WATCHDOG_USEC` (so a
//! hung loop is restarted by `WatchdogSec=`), `STOPPING=1` on the way out. One datagram each
//! to `$NOTIFY_SOCKET` (a path, or `@name` in the abstract namespace); inert when it is unset,
//! as it is outside systemd. Owns the protocol only; `run` calls it.

use std::os::unix::net::{SocketAddr, UnixDatagram};
use std::time::{Duration, Instant};
use tracing::warn;

/// The service manager's socket and the watchdog's period, from the environment systemd sets.
pub struct Notifier {
    /// Dropped at the first failed send: one warning, not one per ping.
    target: Option<(UnixDatagram, SocketAddr)>,
    /// How often to ping: half of WATCHDOG_USEC; `None` without a watchdog.
    ping_every: Option<Duration>,
    last_ping: Option<Instant>,
}

impl Notifier {
    /// From `NOTIFY_SOCKET` and `WATCHDOG_USEC` (`WATCHDOG_PID`, when set, must be ours).
    pub fn from_env() -> Self {
        let socket = std::env::var("NOTIFY_SOCKET").ok();
        let usec = std::env::var("WATCHDOG_USEC").ok();
        let ours = std::env::var("WATCHDOG_PID")
            .ok()
            .is_none_or(|p| p.parse() == Ok(std::process::id()));
        Self::new(socket.as_deref(), usec.as_deref().filter(|_| ours))
    }

    /// From the two variables' values.
    pub fn new(socket: Option<&str>, watchdog_usec: Option<&str>) -> Self {
        let target = socket.and_then(|s| match address(s) {
            Ok(addr) => UnixDatagram::unbound().ok().map(|d| (d, addr)),
            Err(e) => {
                warn!(socket = s, error = %e, "NOTIFY_SOCKET unusable: no service notifications");
                None
            }
        });
        let ping_every = watchdog_usec
            .and_then(|v| v.parse::<u64>().ok())
            .filter(|&us| us > 0)
            .map(|us| Duration::from_micros(us) / 2);
        Self {
            ping_every: ping_every.filter(|_| target.is_some()),
            target,
            last_ping: None,
        }
    }

    /// Whether systemd asked for watchdog pings.
    pub fn watchdog(&self) -> Option<Duration> {
        self.ping_every
    }

    fn send(&mut self, text: &str) {
        if let Some((socket, addr)) = &self.target
            && let Err(e) = socket.send_to_addr(text.as_bytes(), addr)
        {
            warn!(error = %e, "service notification {text:?} not sent; no more will be tried");
            self.target = None;
            self.ping_every = None;
        }
    }

    /// The daemon is up.
    pub fn ready(&mut self) {
        self.send("READY=1");
    }

    /// The daemon is stopping.
    pub fn stopping(&mut self) {
        self.send("STOPPING=1");
    }

    /// The control loop is alive at `now`: a ping when half the watchdog period has passed.
    pub fn alive(&mut self, now: Instant) {
        let Some(every) = self.ping_every else { return };
        if self
            .last_ping
            .is_none_or(|t| now.duration_since(t) >= every)
        {
            self.send("WATCHDOG=1");
            self.last_ping = Some(now);
        }
    }
}

/// `NOTIFY_SOCKET`'s address: a file system path, or `@name` in Linux's abstract namespace.
fn address(s: &str) -> std::io::Result<SocketAddr> {
    match s.strip_prefix('@') {
        Some(name) => abstract_name(name),
        None => SocketAddr::from_pathname(s),
    }
}

#[cfg(target_os = "linux")]
fn abstract_name(name: &str) -> std::io::Result<SocketAddr> {
    use std::os::linux::net::SocketAddrExt;
    SocketAddr::from_abstract_name(name.as_bytes())
}

#[cfg(not(target_os = "linux"))]
fn abstract_name(_: &str) -> std::io::Result<SocketAddr> {
    Err(std::io::Error::new(
        std::io::ErrorKind::Unsupported,
        "abstract socket names are Linux's",
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn receive(socket: &UnixDatagram) -> Vec<String> {
        socket.set_nonblocking(true).unwrap();
        let mut got = Vec::new();
        let mut buf = [0u8; 256];
        while let Ok(n) = socket.recv(&mut buf) {
            got.push(String::from_utf8_lossy(&buf[..n]).into_owned());
        }
        got
    }

    #[test]
    fn ready_watchdog_at_half_the_period_and_stopping() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("notify");
        let manager = UnixDatagram::bind(&path).unwrap();
        let mut n = Notifier::new(path.to_str(), Some("2000000"));
        assert_eq!(n.watchdog(), Some(Duration::from_secs(1)));
        n.ready();
        let t0 = Instant::now();
        n.alive(t0);
        n.alive(t0 + Duration::from_millis(400));
        n.alive(t0 + Duration::from_millis(1000));
        n.stopping();
        assert_eq!(
            receive(&manager),
            ["READY=1", "WATCHDOG=1", "WATCHDOG=1", "STOPPING=1"]
        );
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn an_abstract_socket_is_reached() {
        use std::os::linux::net::SocketAddrExt;
        let name = format!("depthhold-notify-test-{}", std::process::id());
        let addr = SocketAddr::from_abstract_name(name.as_bytes()).unwrap();
        let manager = UnixDatagram::bind_addr(&addr).unwrap();
        Notifier::new(Some(&format!("@{name}")), None).ready();
        assert_eq!(receive(&manager), ["READY=1"]);
    }

    #[test]
    fn outside_systemd_nothing_is_sent_and_nothing_fails() {
        let mut n = Notifier::new(None, Some("1000000"));
        assert_eq!(n.watchdog(), None);
        n.ready();
        n.alive(Instant::now());
        // A socket that is not there: one failed send, then the notifier is off.
        let mut bad = Notifier::new(Some("relative/not-there"), Some("1000000"));
        assert!(bad.watchdog().is_some());
        bad.ready();
        assert_eq!(bad.watchdog(), None);
        bad.alive(Instant::now());
    }
}

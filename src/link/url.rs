//! `--connect` URLs in rust-mavlink's (and MAVProxy's) forms: `udpin:ADDR:PORT`, `udpout:HOST:PORT`,
//! `tcpin:ADDR:PORT`, `tcpout:HOST:PORT`, `serial:DEVICE:BAUD`. Parsing only (no I/O, no name
//! resolution): a malformed URL is refused with the input and the rule it broke, so the daemon
//! stops at start-up instead of retrying a typo forever. Hosts are resolved at connect time.

use std::fmt;
use std::net::Ipv6Addr;
use std::str::FromStr;

/// A parsed connection URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ConnectUrl {
    /// Bind `addr` and answer whoever sent the last datagram.
    UdpIn { addr: String },
    /// Send to `addr` from an ephemeral port.
    UdpOut { addr: String },
    /// Listen on `addr` and serve the first client that connects.
    TcpIn { addr: String },
    /// Connect to the server at `addr`.
    TcpOut { addr: String },
    /// A serial device, 8N1, no flow control.
    Serial { device: String, baud: u32 },
}

/// A URL that does not parse; displays the input and the rule.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("connection URL {input:?}: {reason}")]
pub struct UrlError {
    pub input: String,
    pub reason: String,
}

const FORMS: &str =
    "udpin:ADDR:PORT, udpout:HOST:PORT, tcpin:ADDR:PORT, tcpout:HOST:PORT or serial:DEVICE:BAUD";

impl FromStr for ConnectUrl {
    type Err = UrlError;

    fn from_str(input: &str) -> Result<Self, UrlError> {
        let fail = |reason: String| UrlError {
            input: input.to_string(),
            reason,
        };
        let Some((scheme, rest)) = input.split_once(':') else {
            return Err(fail(format!(
                "expected SCHEME:ADDRESS, one of {FORMS} (e.g. udpin:0.0.0.0:14550)"
            )));
        };
        if let Some(after) = rest.strip_prefix("//") {
            return Err(fail(format!(
                "the {scheme}://… form is not accepted; write e.g. udpin:{after} or udpout:{after}"
            )));
        }
        let net = |rest: &str| parse_host_port(rest).map_err(&fail);
        Ok(match scheme {
            "udpin" => Self::UdpIn { addr: net(rest)? },
            "udpout" => Self::UdpOut { addr: net(rest)? },
            "tcpin" => Self::TcpIn { addr: net(rest)? },
            "tcpout" => Self::TcpOut { addr: net(rest)? },
            "serial" => {
                let (device, baud) = rest.rsplit_once(':').ok_or_else(|| {
                    fail("expected serial:DEVICE:BAUD, e.g. serial:/dev/ttyACM0:115200".into())
                })?;
                if device.is_empty() || device.chars().any(char::is_whitespace) {
                    return Err(fail(format!(
                        "serial device {device:?} must be a non-empty path without spaces"
                    )));
                }
                let baud =
                    baud.parse::<u32>().ok().filter(|&b| b > 0).ok_or_else(|| {
                        fail(format!("baud rate {baud:?} is not a positive integer"))
                    })?;
                Self::Serial {
                    device: device.to_string(),
                    baud,
                }
            }
            other => {
                return Err(fail(format!("unknown scheme {other:?}; expected {FORMS}")));
            }
        })
    }
}

/// `HOST:PORT` with a port 1..=65535; IPv6 literals in brackets.
fn parse_host_port(s: &str) -> Result<String, String> {
    let Some((host, port)) = s.rsplit_once(':') else {
        return Err(format!("{s:?} lacks a port: expected HOST:PORT"));
    };
    if host.is_empty() {
        return Err("missing host before the port (0.0.0.0 listens on all interfaces)".into());
    }
    if let Some(inner) = host.strip_prefix('[') {
        let ok = inner
            .strip_suffix(']')
            .is_some_and(|ip| ip.parse::<Ipv6Addr>().is_ok());
        if !ok {
            return Err(format!("{host:?} is not a bracketed IPv6 address"));
        }
    } else if host.contains(':') {
        return Err(format!(
            "{host:?}: an IPv6 address goes in brackets, e.g. [::1]:{port}"
        ));
    } else if !host
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '_'))
    {
        return Err(format!("{host:?} is neither an IP address nor a host name"));
    }
    match port.parse::<u16>() {
        Ok(p) if p > 0 => Ok(format!("{host}:{p}")),
        _ => Err(format!("port {port:?} is not a number 1..65535")),
    }
}

impl fmt::Display for ConnectUrl {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::UdpIn { addr } => write!(f, "udpin:{addr}"),
            Self::UdpOut { addr } => write!(f, "udpout:{addr}"),
            Self::TcpIn { addr } => write!(f, "tcpin:{addr}"),
            Self::TcpOut { addr } => write!(f, "tcpout:{addr}"),
            Self::Serial { device, baud } => write!(f, "serial:{device}:{baud}"),
        }
    }
}

impl ConnectUrl {
    /// The line rate of a serial link (bits per second), `None` for a network link.
    pub fn baud(&self) -> Option<u32> {
        match self {
            Self::Serial { baud, .. } => Some(*baud),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ok(s: &str) -> ConnectUrl {
        s.parse().unwrap_or_else(|e| panic!("{s}: {e}"))
    }

    fn err(s: &str) -> String {
        match s.parse::<ConnectUrl>() {
            Ok(u) => panic!("{s} parsed as {u:?}"),
            Err(e) => {
                assert_eq!(e.input, s);
                e.to_string()
            }
        }
    }

    #[test]
    fn good_urls_parse_and_display_back() {
        for (s, want) in [
            (
                "udpin:0.0.0.0:14550",
                ConnectUrl::UdpIn {
                    addr: "0.0.0.0:14550".into(),
                },
            ),
            (
                "udpout:127.0.0.1:14551",
                ConnectUrl::UdpOut {
                    addr: "127.0.0.1:14551".into(),
                },
            ),
            (
                "tcpin:0.0.0.0:5760",
                ConnectUrl::TcpIn {
                    addr: "0.0.0.0:5760".into(),
                },
            ),
            (
                "tcpout:localhost:5777",
                ConnectUrl::TcpOut {
                    addr: "localhost:5777".into(),
                },
            ),
            (
                "udpout:blueos.local:14550",
                ConnectUrl::UdpOut {
                    addr: "blueos.local:14550".into(),
                },
            ),
            (
                "udpin:[::]:14550",
                ConnectUrl::UdpIn {
                    addr: "[::]:14550".into(),
                },
            ),
            (
                "serial:/dev/ttyACM0:115200",
                ConnectUrl::Serial {
                    device: "/dev/ttyACM0".into(),
                    baud: 115_200,
                },
            ),
            (
                "serial:/dev/serial/by-path/pci-0000:00:14.0-usb-0:1:1.0:921600",
                ConnectUrl::Serial {
                    device: "/dev/serial/by-path/pci-0000:00:14.0-usb-0:1:1.0".into(),
                    baud: 921_600,
                },
            ),
        ] {
            let u = ok(s);
            assert_eq!(u, want, "{s}");
            assert_eq!(u.to_string(), s);
            assert_eq!(u.to_string().parse::<ConnectUrl>().unwrap(), u);
        }
        assert_eq!(ok("serial:/dev/ttyS0:57600").baud(), Some(57_600));
        assert_eq!(ok("tcpout:1.2.3.4:5760").baud(), None);
    }

    #[test]
    fn bad_urls_say_what_is_wrong() {
        for (s, needle) in [
            ("", "expected SCHEME:ADDRESS"),
            ("14550", "expected SCHEME:ADDRESS"),
            ("udp://127.0.0.1:14550", "udpin:127.0.0.1:14550"),
            ("udp:127.0.0.1:14550", "unknown scheme \"udp\""),
            ("UDPIN:0.0.0.0:14550", "unknown scheme"),
            ("file:/tmp/x.tlog", "unknown scheme \"file\""),
            ("udpin:14550", "lacks a port"),
            ("udpin::14550", "missing host"),
            ("udpin:0.0.0.0:", "port \"\""),
            ("udpin:0.0.0.0:0", "port \"0\""),
            ("udpout:127.0.0.1:65536", "1..65535"),
            ("tcpout:127.0.0.1:http", "port \"http\""),
            ("udpin:::1:14550", "brackets"),
            ("udpin:[::1:14550", "bracketed IPv6"),
            ("udpin:[zz]:14550", "bracketed IPv6"),
            (
                "tcpout:my host:5760",
                "neither an IP address nor a host name",
            ),
            ("serial:/dev/ttyACM0", "serial:DEVICE:BAUD"),
            ("serial::115200", "non-empty path"),
            ("serial:/dev/ttyACM0:fast", "baud rate \"fast\""),
            ("serial:/dev/ttyACM0:0", "baud rate \"0\""),
        ] {
            let e = err(s);
            assert!(e.contains(needle), "{s}: {e:?} lacks {needle:?}");
            assert!(e.contains(&format!("{s:?}")), "{e} names the input");
        }
    }
}

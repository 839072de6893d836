//! Link URIs: `tcp://HOST:PORT`, `serial:///dev/ttyUSB0?baud=N`, `sim`.

use super::LinkError;

/// Default serial baud rate.
pub const DEFAULT_BAUD: u32 = 115_200;

/// A parsed link URI.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkUri {
    /// TCP to `host:port`.
    Tcp {
        /// Host name or address.
        host: String,
        /// Port.
        port: u16,
    },
    /// A serial port.
    Serial {
        /// Device path.
        path: String,
        /// Baud rate.
        baud: u32,
    },
    /// The simulated board in this process.
    Sim,
}

impl LinkUri {
    /// Parse a URI; errors name the part that is wrong.
    pub fn parse(uri: &str) -> Result<Self, LinkError> {
        let bad = |reason: String| LinkError::BadUri {
            uri: uri.to_string(),
            reason,
        };
        let s = uri.trim();
        if s == "sim" || s == "sim://" {
            return Ok(LinkUri::Sim);
        }
        if let Some(rest) = s.strip_prefix("tcp://") {
            let rest = rest.trim_end_matches('/');
            let (host, port) = rest
                .rsplit_once(':')
                .ok_or_else(|| bad("missing :PORT after the host".into()))?;
            let host = host.trim_start_matches('[').trim_end_matches(']');
            if host.is_empty() {
                return Err(bad("empty host".into()));
            }
            let port: u16 = port
                .parse()
                .map_err(|_| bad(format!("port {port:?} is not a number in 1..=65535")))?;
            if port == 0 {
                return Err(bad("port 0 cannot be connected to".into()));
            }
            return Ok(LinkUri::Tcp {
                host: host.to_string(),
                port,
            });
        }
        if let Some(rest) = s.strip_prefix("serial://") {
            let (path, query) = match rest.split_once('?') {
                Some((p, q)) => (p, Some(q)),
                None => (rest, None),
            };
            if path.is_empty() {
                return Err(bad("empty device path".into()));
            }
            let mut baud = DEFAULT_BAUD;
            if let Some(q) = query {
                for kv in q.split('&').filter(|kv| !kv.is_empty()) {
                    match kv.split_once('=') {
                        Some(("baud", v)) => {
                            baud = v.parse().ok().filter(|b: &u32| *b > 0).ok_or_else(|| {
                                bad(format!("baud {v:?} is not a positive number"))
                            })?;
                        }
                        _ => {
                            return Err(bad(format!(
                                "unknown query parameter {kv:?} (only baud=N)"
                            )))
                        }
                    }
                }
            }
            return Ok(LinkUri::Serial {
                path: path.to_string(),
                baud,
            });
        }
        Err(bad("unknown scheme".into()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn good_uris_parse() {
        assert_eq!(LinkUri::parse("sim").unwrap(), LinkUri::Sim);
        assert_eq!(
            LinkUri::parse("tcp://127.0.0.1:7000").unwrap(),
            LinkUri::Tcp {
                host: "127.0.0.1".into(),
                port: 7000
            }
        );
        assert_eq!(
            LinkUri::parse("tcp://[::1]:80").unwrap(),
            LinkUri::Tcp {
                host: "::1".into(),
                port: 80
            }
        );
        assert_eq!(
            LinkUri::parse("serial:///dev/ttyUSB0?baud=230400").unwrap(),
            LinkUri::Serial {
                path: "/dev/ttyUSB0".into(),
                baud: 230_400
            }
        );
        assert_eq!(
            LinkUri::parse("serial:///dev/ttyACM1").unwrap(),
            LinkUri::Serial {
                path: "/dev/ttyACM1".into(),
                baud: DEFAULT_BAUD
            }
        );
    }

    #[test]
    fn bad_uris_say_why() {
        for (uri, why) in [
            ("udp://x:1", "unknown scheme"),
            ("tcp://host", "missing :PORT"),
            ("tcp://:80", "empty host"),
            ("tcp://h:99999", "port"),
            ("tcp://h:0", "port 0"),
            ("serial://", "empty device"),
            ("serial:///dev/x?baud=fast", "baud"),
            ("serial:///dev/x?parity=odd", "unknown query"),
        ] {
            let e = LinkUri::parse(uri).unwrap_err().to_string();
            assert!(e.contains(why), "{uri}: {e}");
        }
    }
}

//! TCP transport: `tcp://HOST:PORT` (std `TcpStream`, `TCP_NODELAY`, timeouts).

use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::time::Duration;

use super::session::Transport;
use super::LinkError;

/// Connect timeout.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(2);
/// Write timeout (a board that stops reading is a lost link).
const WRITE_TIMEOUT: Duration = Duration::from_millis(200);

/// A TCP connection to a board (or `serra sim`).
pub struct TcpTransport {
    host: String,
    port: u16,
    addrs: Vec<SocketAddr>,
    stream: Option<TcpStream>,
}

impl TcpTransport {
    /// Resolve and connect.
    pub fn open(host: &str, port: u16) -> Result<Self, LinkError> {
        let target = format!("tcp://{host}:{port}");
        let addrs: Vec<SocketAddr> = (host, port)
            .to_socket_addrs()
            .map_err(|e| LinkError::Open {
                target: target.clone(),
                reason: format!("cannot resolve host: {e}"),
            })?
            .collect();
        if addrs.is_empty() {
            return Err(LinkError::Open {
                target,
                reason: "host resolves to no address".into(),
            });
        }
        let mut t = Self {
            host: host.to_string(),
            port,
            addrs,
            stream: None,
        };
        t.reopen()
            .map_err(|reason| LinkError::Open { target, reason })?;
        Ok(t)
    }

    fn connect_any(&self) -> Result<TcpStream, String> {
        let mut last = String::from("no address");
        for a in &self.addrs {
            match TcpStream::connect_timeout(a, CONNECT_TIMEOUT) {
                Ok(s) => {
                    s.set_nodelay(true)
                        .map_err(|e| format!("TCP_NODELAY: {e}"))?;
                    s.set_write_timeout(Some(WRITE_TIMEOUT))
                        .map_err(|e| format!("write timeout: {e}"))?;
                    return Ok(s);
                }
                Err(e) => last = format!("{a}: {e}"),
            }
        }
        Err(last)
    }
}

impl Transport for TcpTransport {
    fn send(&mut self, bytes: &[u8]) -> Result<(), String> {
        let s = self.stream.as_mut().ok_or("not connected")?;
        s.write_all(bytes).map_err(|e| format!("write: {e}"))
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, String> {
        let s = self.stream.as_mut().ok_or("not connected")?;
        s.set_read_timeout(Some(timeout.max(Duration::from_micros(50))))
            .map_err(|e| format!("read timeout: {e}"))?;
        match s.read(buf) {
            Ok(0) => {
                self.stream = None;
                Err("the board closed the connection".into())
            }
            Ok(n) => Ok(n),
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => Ok(0),
            Err(e) if e.kind() == ErrorKind::Interrupted => Ok(0),
            Err(e) => {
                self.stream = None;
                Err(format!("read: {e}"))
            }
        }
    }

    fn reopen(&mut self) -> Result<(), String> {
        if let Some(s) = self.stream.take() {
            let _ = s.shutdown(std::net::Shutdown::Both);
        }
        self.stream = Some(self.connect_any()?);
        Ok(())
    }

    fn describe(&self) -> String {
        format!("tcp://{}:{}", self.host, self.port)
    }
}

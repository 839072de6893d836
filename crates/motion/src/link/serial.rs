//! Serial transport: `serial:///dev/ttyUSB0?baud=N` (8N1, no flow control).

use std::io::{ErrorKind, Read, Write};
use std::time::Duration;

use serialport::SerialPort;

use super::session::Transport;
use super::LinkError;

/// A serial port to a board.
pub struct SerialTransport {
    path: String,
    baud: u32,
    port: Option<Box<dyn SerialPort>>,
}

impl SerialTransport {
    /// Open the port.
    pub fn open(path: &str, baud: u32) -> Result<Self, LinkError> {
        let mut t = Self {
            path: path.to_string(),
            baud,
            port: None,
        };
        t.reopen().map_err(|reason| LinkError::Open {
            target: t.describe(),
            reason,
        })?;
        Ok(t)
    }
}

impl Transport for SerialTransport {
    fn send(&mut self, bytes: &[u8]) -> Result<(), String> {
        let p = self.port.as_mut().ok_or("not open")?;
        p.write_all(bytes).map_err(|e| format!("write: {e}"))?;
        p.flush().map_err(|e| format!("flush: {e}"))
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, String> {
        let p = self.port.as_mut().ok_or("not open")?;
        p.set_timeout(timeout.max(Duration::from_micros(100)))
            .map_err(|e| format!("timeout: {e}"))?;
        match p.read(buf) {
            Ok(n) => Ok(n),
            Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock) => Ok(0),
            Err(e) if e.kind() == ErrorKind::Interrupted => Ok(0),
            Err(e) => {
                self.port = None;
                Err(format!("read: {e}"))
            }
        }
    }

    fn reopen(&mut self) -> Result<(), String> {
        self.port = None;
        let p = serialport::new(&self.path, self.baud)
            .data_bits(serialport::DataBits::Eight)
            .parity(serialport::Parity::None)
            .stop_bits(serialport::StopBits::One)
            .flow_control(serialport::FlowControl::None)
            .timeout(Duration::from_millis(10))
            .open()
            .map_err(|e| format!("{e}"))?;
        self.port = Some(p);
        Ok(())
    }

    fn describe(&self) -> String {
        format!("serial://{}?baud={}", self.path, self.baud)
    }
}

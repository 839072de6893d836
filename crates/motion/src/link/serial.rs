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

#[cfg(all(test, unix))]
mod tests {
    use std::io::{Read, Write};
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    use std::time::Duration;

    use serialport::{SerialPort, TTYPort};

    use super::*;
    use crate::link::{connect, HostCommand};
    use crate::sim::{SimBoard, SimConfig};

    /// A session over a pseudo-terminal, the simulated board at the master end.
    #[test]
    fn session_over_a_pty() {
        let Ok((mut master, slave)) = TTYPort::pair() else {
            eprintln!("no pseudo-terminals here; skipped");
            return;
        };
        let Some(name) = slave.name() else { return };
        drop(slave);
        let stop = Arc::new(AtomicBool::new(false));
        let s2 = Arc::clone(&stop);
        let board_thread = std::thread::spawn(move || {
            let mut board = SimBoard::new(SimConfig::reference()).unwrap();
            let _ = master.set_timeout(Duration::from_millis(1));
            let mut buf = [0u8; 256];
            while !s2.load(Ordering::Relaxed) {
                if let Ok(n) = master.read(&mut buf) {
                    let mut out = Vec::new();
                    board.receive_bytes(&buf[..n], &mut out);
                    for r in out {
                        let _ = master.write_all(&r);
                    }
                }
                board.step();
            }
            board.counters
        });
        let mut link = connect(&format!("serial://{name}?baud=115200")).unwrap();
        assert!(link.describe().starts_with("serial://"));
        assert_eq!(link.board().cycle_hz, 250);
        let mut got = 0;
        for _ in 0..50 {
            if link.cycle(&HostCommand::default()).unwrap().is_some() {
                got += 1;
            }
        }
        stop.store(true, Ordering::Relaxed);
        let counters = board_thread.join().unwrap();
        // Replies that miss the 3.2 ms window on a busy machine are late,
        // not lost: count only that most came back and every frame was clean.
        assert!(got >= 10, "{got} of 50");
        assert!(counters.commands_applied >= 40, "{counters:?}");
        assert_eq!(counters.frames_bad, 0);
    }

    #[test]
    fn missing_port_is_a_clear_error() {
        let e = SerialTransport::open("/dev/serra-no-such-port", 9600)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("/dev/serra-no-such-port"), "{e}");
    }
}

//! A minimal adapter: a hardware link shared between the controller and an
//! observer, so that a benchmark or the CLI can look at the in-process
//! simulator's truth (the actuators' real positions, the commands the
//! board applied) while the controller drives it through the ordinary
//! [`HardwareLink`] trait.

use std::sync::{Arc, Mutex, MutexGuard};

use crate::link::{BoardInfo, BoardStatus, HardwareLink, HostCommand, LinkError, LinkStats};

/// A link behind a shared lock; clone it to keep a handle for observing.
pub struct SharedLink<L: HardwareLink> {
    inner: Arc<Mutex<L>>,
    info: BoardInfo,
}

impl<L: HardwareLink> SharedLink<L> {
    /// Share `link`.
    pub fn new(link: L) -> Self {
        let info = *link.board();
        Self {
            inner: Arc::new(Mutex::new(link)),
            info,
        }
    }

    /// Another handle on the same link.
    pub fn observer(&self) -> Self {
        Self {
            inner: self.inner.clone(),
            info: self.info,
        }
    }

    /// Lock the link (a poisoned lock is taken over: the link has no
    /// invariants a panic elsewhere could break).
    pub fn lock(&self) -> MutexGuard<'_, L> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }
}

impl<L: HardwareLink> HardwareLink for SharedLink<L> {
    fn board(&self) -> &BoardInfo {
        &self.info
    }

    fn cycle(&mut self, cmd: &HostCommand) -> Result<Option<BoardStatus>, LinkError> {
        self.lock().cycle(cmd)
    }

    fn reconnect(&mut self) -> Result<(), LinkError> {
        let mut l = self.lock();
        l.reconnect()?;
        let info = *l.board();
        drop(l);
        self.info = info;
        Ok(())
    }

    fn stats(&self) -> LinkStats {
        self.lock().stats()
    }

    fn note_missed_cycle(&mut self) {
        self.lock().note_missed_cycle()
    }

    fn describe(&self) -> String {
        self.lock().describe()
    }

    fn simulated_time(&self) -> bool {
        self.lock().simulated_time()
    }
}
